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

    /// The first piece `[a, b] ⊂ [0, 1]` on which the polynomial falls from
    /// `≥ 0` to `< 0` with exactly one root inside: it holds the first
    /// crossing from the positive side. `None` if it never goes negative.
    ///
    /// Root isolation in the Bernstein basis: by Descartes' rule the number
    /// of sign changes of the Bernstein coefficients on an interval bounds
    /// the number of roots there, and equals it when it is 0 or 1. Pieces
    /// with more are halved (de Casteljau) until each has at most one, left
    /// first. Two roots are separated however close they are, down to a
    /// width of 2^-50; a touch without crossing (even multiplicity) is no
    /// descent.
    pub(crate) fn first_descent(&self) -> Option<(f64, f64)> {
        let d = self.deg;
        let mut b = [0.0; MAX_COEFFS + 1];
        // b_i = Σ_{j ≤ i} C(i, j) / C(d, j) a_j
        for (i, bi) in b.iter_mut().enumerate().take(d + 1) {
            let mut v = 0.0;
            for j in 0..=i {
                v += binomial(i, j) / binomial(d, j) * self.c[j];
            }
            *bi = v;
        }
        descent_in(&b[..=d], 0.0, 1.0, 0)
    }
}

/// Pascal's triangle up to degree 8, built at compile time.
const BINOMIAL: [[f64; MAX_COEFFS + 1]; MAX_COEFFS + 1] = {
    let mut t = [[0.0; MAX_COEFFS + 1]; MAX_COEFFS + 1];
    let mut n = 0;
    while n <= MAX_COEFFS {
        t[n][0] = 1.0;
        let mut k = 1;
        while k <= n {
            t[n][k] = t[n - 1][k - 1] + if k < n { t[n - 1][k] } else { 0.0 };
            k += 1;
        }
        n += 1;
    }
    t
};

#[inline]
fn binomial(n: usize, k: usize) -> f64 {
    BINOMIAL[n][k]
}

/// Sign changes of a coefficient sequence, zeros skipped.
fn variations(b: &[f64]) -> usize {
    let mut count = 0;
    let mut last = 0.0;
    for &v in b {
        if v != 0.0 {
            if last != 0.0 && (v > 0.0) != (last > 0.0) {
                count += 1;
            }
            last = v;
        }
    }
    count
}

/// First descent of the polynomial with Bernstein coefficients `b` on
/// `[lo, hi]` (its end values are `b[0]` and `b[d]`).
fn descent_in(b: &[f64], lo: f64, hi: f64, depth: usize) -> Option<(f64, f64)> {
    let d = b.len() - 1;
    match variations(b) {
        0 => None,
        1 => (b[0] >= 0.0 && b[d] < 0.0).then_some((lo, hi)),
        _ if depth >= 50 => (b[0] >= 0.0 && b[d] < 0.0).then_some((lo, hi)),
        _ => {
            // de Casteljau at the midpoint
            let mut left = [0.0; MAX_COEFFS + 1];
            let mut right = [0.0; MAX_COEFFS + 1];
            let mut w = [0.0; MAX_COEFFS + 1];
            w[..=d].copy_from_slice(b);
            for k in 0..=d {
                left[k] = w[0];
                right[d - k] = w[d - k];
                for j in 0..d - k {
                    w[j] = 0.5 * (w[j] + w[j + 1]);
                }
            }
            let mid = 0.5 * (lo + hi);
            descent_in(&left[..=d], lo, mid, depth + 1).or_else(|| {
                // the left piece ended on the positive side (or at zero)
                descent_in(&right[..=d], mid, hi, depth + 1)
            })
        }
    }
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
    let mut zero_run = 0; // consecutive exact zeros at the left end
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
            // a is an exact zero: the first negative point is just past it,
            // unless g is zero over a plateau (rounding): search its end with
            // doubling steps
            a + tol * f64::powi(2.0, zero_run.min(1000))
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
        zero_run = if gc == 0.0 { zero_run + 1 } else { 0 };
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
        // p falls through its first root 0.5 − 1e-5 on the first piece
        let (a, b) = p.first_descent().unwrap();
        assert!(a <= 0.5 - 1e-5 && (0.5 - 1e-5..=0.5).contains(&b), "({a}, {b})");
        // −p is negative, positive on (0.5 − 1e-5, 0.5 + 1e-5), negative
        // again: its first descent is the one through 0.5 + 1e-5, separated
        // from the rise 2e-5 before it
        let neg = GuardPoly { c: c.map(|v| -v), deg: 2 };
        let (a, b) = neg.first_descent().unwrap();
        assert!((0.5 - 1e-5..=0.5 + 1e-5).contains(&a) && b >= 0.5 + 1e-5, "({a}, {b})");
        // conditioning: rounding of p (~ε·0.25) over its slope 2e-5 ≈ 1.4e-12
        let g = |t: f64| neg.eval(t);
        let br = bracket(a, g(a), b, g(b), g);
        assert!((br.after - (0.5 + 1e-5)).abs() < 1e-11);
        // a touch without crossing is no descent: (θ − 0.3)²
        let mut t = [0.0; MAX_COEFFS + 1];
        t[0] = 0.09;
        t[1] = -0.6;
        t[2] = 1.0;
        assert_eq!(GuardPoly { c: t, deg: 2 }.first_descent(), None);
    }

    /// `roots`' Convergency with a relative tolerance of 4 ulp of x and
    /// no early exit on a small |y| (which an event time must not take).
    struct Relative;
    impl roots::Convergency<f64> for Relative {
        fn is_root_found(&mut self, y: f64) -> bool {
            y == 0.0
        }
        fn is_converged(&mut self, x1: f64, x2: f64) -> bool {
            (x1 - x2).abs() <= 4.0 * f64::EPSILON * x1.abs().max(x2.abs())
        }
        fn is_iteration_limit_reached(&mut self, iter: usize) -> bool {
            iter > 200
        }
    }

    /// Why event location uses our own bracketing rather than
    /// `roots::find_root_brent`: on guard-like functions it needs no more
    /// evaluations for the same relative tolerance (measured here), and it
    /// returns both sides of the zero, which the event engine needs to
    /// restart on the right one; Brent returns one point, either side.
    #[test]
    fn bracketing_is_no_costlier_than_brent_and_gives_both_sides() {
        type Case = (&'static str, fn(f64) -> f64, f64, f64);
        let cases: [Case; 4] = [
            ("cos t - t", |t| t.cos() - t, 0.0, 1.0),
            ("-(t^3 - 2t - 5)", |t| -(t * t * t - 2.0 * t - 5.0), 2.0, 3.0),
            ("2 - exp t", |t| 2.0 - t.exp(), 0.0, 3.0),
            ("steep: 1 - 1e6 (t - 0.3)", |t| 1.0 - 1e6 * (t - 0.3), 0.0, 1.0),
        ];
        let (mut ours, mut brent) = (0, 0);
        for (name, f, a, b) in cases {
            let br = bracket(a, f(a), b, f(b), f);
            assert!(f(br.before) >= 0.0 && f(br.after) < 0.0, "{name}");
            let mut n = 0;
            let r = roots::find_root_brent(
                a,
                b,
                |t| {
                    n += 1;
                    f(t)
                },
                &mut Relative,
            )
            .unwrap();
            assert!((r - br.after).abs() <= 8.0 * f64::EPSILON * r.abs().max(1.0), "{name}: {r} vs {br:?}");
            // both counts include the two end values
            println!("{name}: bracket {} evaluations, roots' Brent {n}", br.evals + 2);
            ours += br.evals + 2;
            brent += n;
        }
        println!("total: bracket {ours}, Brent {brent}");
        assert!(ours <= brent, "bracket {ours} vs Brent {brent}");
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
