//! Finding where a guard changes sign inside one accepted step.
//!
//! Two tools:
//!
//! - [`GuardPoly`]: a guard affine in the state composed with the dense
//!   output is a polynomial in the step fraction θ (degree ≤ 7). Its real
//!   roots in (0, 1] are isolated exactly: the roots of p lie in the
//!   monotone pieces between consecutive roots of p′, which are found the
//!   same way, recursively down to degree 1. So no crossing of an affine
//!   guard inside an examined step is missed, however close two are.
//! - [`bracket`]: Anderson–Björck (Illinois family) on any scalar function
//!   of t with a sign change, keeping a bracket to the end and returning both
//!   sides, so the caller can restart exactly on the side it needs. It stops
//!   when the bracket is 4 ulp of t wide (relative, unlike `roots`'
//!   absolute tolerance).

use crate::dense::MAX_COEFFS;

/// Polynomial in θ, ascending coefficients, degree < 9.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GuardPoly {
    c: [f64; MAX_COEFFS + 1],
    deg: usize,
}

impl GuardPoly {
    /// Expand `d + nested(θ; r)` (Hairer's nested dense form, see
    /// [`crate::dense`]) into monomials.
    pub(crate) fn from_nested(r: &[f64], d: f64) -> Self {
        let k = r.len();
        let mut acc = [0.0; MAX_COEFFS + 1];
        let mut deg = 0;
        if k == 0 {
            acc[0] = d;
            return GuardPoly { c: acc, deg: 0 };
        }
        acc[0] = r[k - 1];
        // acc ← r_j + m_{j+1}·acc, with m = θ for odd j+1 and 1 − θ for even.
        for j in (0..k - 1).rev() {
            let by_theta = (j + 1) % 2 == 1;
            let mut next = [0.0; MAX_COEFFS + 1];
            for p in 0..=deg {
                if by_theta {
                    next[p + 1] += acc[p];
                } else {
                    // (1 − θ)·θ^p = θ^p − θ^(p+1)
                    next[p] += acc[p];
                    next[p + 1] -= acc[p];
                }
            }
            deg += 1;
            next[0] += r[j];
            acc = next;
        }
        acc[0] += d;
        let mut p = GuardPoly { c: acc, deg };
        p.trim();
        p
    }

    fn trim(&mut self) {
        while self.deg > 0 && self.c[self.deg] == 0.0 {
            self.deg -= 1;
        }
    }

    #[inline]
    pub(crate) fn eval(&self, th: f64) -> f64 {
        let mut v = 0.0;
        for p in (0..=self.deg).rev() {
            v = v * th + self.c[p];
        }
        v
    }

    fn derivative(&self) -> GuardPoly {
        let mut c = [0.0; MAX_COEFFS + 1];
        if self.deg == 0 {
            return GuardPoly { c, deg: 0 };
        }
        for p in 1..=self.deg {
            c[p - 1] = p as f64 * self.c[p];
        }
        GuardPoly { c, deg: self.deg - 1 }
    }

    /// The first monotone piece `[a, b] ⊂ [0, 1]` on which the polynomial
    /// falls from `≥ 0` to `< 0`: it holds the first crossing from the
    /// positive side. `None` if the polynomial never goes negative there.
    pub(crate) fn first_descent(&self) -> Option<(f64, f64)> {
        let mut crit = Vec::new();
        if self.deg > 1 {
            self.derivative().critical_points(0.0, 1.0, &mut crit);
        }
        let mut a = 0.0;
        for b in crit.into_iter().chain(std::iter::once(1.0)) {
            if self.eval(a) >= 0.0 && self.eval(b) < 0.0 {
                return Some((a, b));
            }
            a = b;
        }
        None
    }

    /// Sorted real roots in `[lo, hi]` (sign changes only; a root of even
    /// multiplicity, a touch without crossing, is not reported).
    pub(crate) fn sign_changes(&self, lo: f64, hi: f64, out: &mut Vec<f64>) {
        out.clear();
        if self.deg == 0 {
            return;
        }
        let mut crit = Vec::new();
        if self.deg > 1 {
            self.derivative().critical_points(lo, hi, &mut crit);
        }
        let mut a = lo;
        let mut pa = self.eval(a);
        for b in crit.into_iter().chain(std::iter::once(hi)) {
            let pb = self.eval(b);
            if (pa < 0.0 && pb > 0.0) || (pa > 0.0 && pb < 0.0) {
                out.push(bisect_poly(self, a, b, pa));
            }
            if pb != 0.0 {
                a = b;
                pa = pb;
            }
        }
    }

    /// Roots of this polynomial (the derivative of the caller's) in
    /// `(lo, hi)`, sorted: every point where the caller's polynomial may
    /// turn. Includes roots of even multiplicity as the sign test misses them
    /// only for this derivative; for the caller a double root of p′ is an
    /// inflection, harmless as a split point.
    fn critical_points(&self, lo: f64, hi: f64, out: &mut Vec<f64>) {
        let mut roots = Vec::new();
        self.sign_changes(lo, hi, &mut roots);
        out.extend(roots.into_iter().filter(|&r| r > lo && r < hi));
    }
}

/// Bisection to full precision on a monotone piece of a polynomial
/// (`pa = p(a)`, sign change on `[a, b]`).
fn bisect_poly(p: &GuardPoly, mut a: f64, mut b: f64, pa: f64) -> f64 {
    let sa = pa > 0.0;
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let pm = p.eval(m);
        if pm == 0.0 {
            return m;
        }
        if (pm > 0.0) == sa {
            a = m;
        } else {
            b = m;
        }
    }
    b
}

/// First point where `g` (a guard times its side, `g(ta) = ga ≥ 0`) turns
/// negative in `[ta, tb]`, for guards that are not affine: sample 8 equal
/// sub-intervals; failing a sign change, if the lowest interior sample is a
/// local minimum within half of `min(ga, gb)` of zero, search the dip by
/// golden section. Returns a bracket `(lo, hi)` with `g(lo) ≥ 0 > g(hi)` and
/// the number of evaluations of `g`. A pair of zeros closer together than
/// a sub-interval with no sampled dip between them is not seen.
pub(crate) fn sampled_descent(
    ta: f64,
    tb: f64,
    ga: f64,
    gb: f64,
    mut g: impl FnMut(f64) -> f64,
) -> (Option<(f64, f64)>, usize) {
    const SAMPLES: usize = 8;
    let mut evals = 0;
    let mut samples = [(ta, ga); SAMPLES + 1];
    for k in 1..=SAMPLES {
        let t = if k == SAMPLES { tb } else { ta + (tb - ta) * k as f64 / SAMPLES as f64 };
        let v = if k == SAMPLES { gb } else { g(t) };
        evals += usize::from(k != SAMPLES);
        samples[k] = (t, v);
        if v < 0.0 && samples[k - 1].1 >= 0.0 {
            return (Some((samples[k - 1].0, t)), evals);
        }
    }
    let m = (1..SAMPLES).min_by(|&a, &b| samples[a].1.total_cmp(&samples[b].1)).unwrap_or(1);
    let (tm, gm) = samples[m];
    let is_dip = gm < 0.5 * ga.min(gb) && gm <= samples[m - 1].1 && gm <= samples[m + 1].1;
    if !is_dip {
        return (None, evals);
    }
    // golden section for the minimum of g on the two sub-intervals around tm
    const PHI: f64 = 0.618_033_988_749_894_9;
    let left = samples[m - 1].0;
    let (mut lo, mut hi) = (left, samples[m + 1].0);
    let (mut c, mut d) = (hi - PHI * (hi - lo), lo + PHI * (hi - lo));
    let (mut gc, mut gd) = (g(c), g(d));
    evals += 2;
    for _ in 0..60 {
        if gc < 0.0 {
            return (Some((left, c)), evals);
        }
        if gd < 0.0 {
            // g ≥ 0 on [left, c] is not known: bracket from the left sample
            return (Some((left, d)), evals);
        }
        if hi - lo <= 4.0 * f64::EPSILON * tm.abs().max(1.0) {
            break;
        }
        if gc < gd {
            hi = d;
            d = c;
            gd = gc;
            c = hi - PHI * (hi - lo);
            gc = g(c);
        } else {
            lo = c;
            c = d;
            gc = gd;
            d = lo + PHI * (hi - lo);
            gd = g(d);
        }
        evals += 1;
    }
    (None, evals)
}

/// The result of bracketing: the last point still on the old side and the
/// first point on the new side, at most 4 ulp apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bracket {
    pub(crate) before: f64,
    pub(crate) after: f64,
    pub(crate) evals: usize,
}

/// Anderson–Björck bracketing of the first point where `g` becomes negative
/// in `[a, b]`, given `g(a) ≥ 0 > g(b)` (g is the guard times the old side).
pub(crate) fn bracket(mut a: f64, mut ga: f64, mut b: f64, mut gb: f64, mut g: impl FnMut(f64) -> f64) -> Bracket {
    let mut evals = 0;
    let mut last_side = 0i8; // which end moved last: -1 left, +1 right
    for it in 0..200 {
        let tol = 4.0 * f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        if b - a <= tol {
            break;
        }
        // Secant of the (Anderson–Björck scaled) end values; bisect every
        // 8th iteration or when the secant falls outside, to bound the worst
        // case. When the secant would move the same end again by less than
        // the tolerance, step just past it instead, to close the bracket from
        // the other side (secant methods converge from one side only).
        let mut c = if ga == 0.0 {
            // a is an exact zero: the first negative point is just past it
            a + tol
        } else {
            let s = if it % 8 != 7 { b - gb * (b - a) / (gb - ga) } else { 0.5 * (a + b) };
            if last_side == 1 && (b - s) < tol {
                b - tol
            } else if last_side == -1 && (s - a) < tol {
                a + tol
            } else {
                s
            }
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let gc = g(c);
        evals += 1;
        if gc.is_nan() {
            // A guard that cannot be evaluated here: keep the bracket.
            break;
        }
        if gc < 0.0 {
            // right end moves; Anderson–Björck scaling of the fixed left end
            if last_side == 1 {
                let m = 1.0 - gc / gb;
                ga *= if m > 0.0 { m } else { 0.5 };
            }
            b = c;
            gb = gc;
            last_side = 1;
        } else {
            if last_side == -1 {
                let m = 1.0 - gc / ga.max(f64::MIN_POSITIVE);
                gb *= if m > 0.0 { m } else { 0.5 };
            }
            a = c;
            ga = gc;
            last_side = -1;
        }
    }
    Bracket { before: a, after: b, evals }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_expansion_matches_nested_evaluation() {
        let r = [0.3, -1.2, 0.7, 2.5, -0.4, 1.1, -3.0, 0.25];
        for k in 1..=8 {
            let p = GuardPoly::from_nested(&r[..k], 0.1);
            for &th in &[0.0, 0.2, 0.5, 0.77, 1.0] {
                let direct = 0.1 + crate::dense::nested_eval(th, r[..k].iter().copied());
                assert!((p.eval(th) - direct).abs() < 1e-13, "k = {k}, θ = {th}");
            }
        }
    }

    #[test]
    fn close_double_root_pair_is_isolated() {
        // (θ − 0.5)² − 1e-10: roots 0.5 ± 1e-5
        let mut c = [0.0; MAX_COEFFS + 1];
        c[0] = 0.25 - 1e-10;
        c[1] = -1.0;
        c[2] = 1.0;
        let p = GuardPoly { c, deg: 2 };
        let mut roots = Vec::new();
        p.sign_changes(0.0, 1.0, &mut roots);
        assert_eq!(roots.len(), 2);
        assert!((roots[0] - (0.5 - 1e-5)).abs() < 1e-12);
        assert!((roots[1] - (0.5 + 1e-5)).abs() < 1e-12);
    }

    #[test]
    fn bracket_is_tight_and_ordered() {
        let root = 0.7390851332151607; // cos x = x
        let g = |t: f64| t.cos() - t;
        let br = bracket(0.0, g(0.0), 1.0, g(1.0), g);
        assert!(g(br.before) >= 0.0 && g(br.after) < 0.0);
        assert!(br.after - br.before <= 4.0 * f64::EPSILON);
        // the root lies in the bracket, 4 ulp wide
        assert!(br.before <= root + f64::EPSILON && br.after >= root - f64::EPSILON);
        assert!(br.evals < 20, "{} evaluations: {br:?}", br.evals);
    }
}
