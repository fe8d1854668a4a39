//! Finding where a guard changes sign inside one accepted step, in the
//! step fraction θ ∈ [0, 1] (whose resolution does not degrade with |t|).
//!
//! Two tools:
//!
//! - [`GuardPoly`]: a guard affine in the state composed with the dense
//!   output is a polynomial in θ (degree ≤ 7). Its real roots are isolated
//!   exactly in the Bernstein basis (Descartes' rule of signs, de Casteljau
//!   halving): no crossing of an affine guard is missed, however close two
//!   are. The same basis certifies that a polynomial is nonnegative on
//!   [0, 1] (all Bernstein coefficients ≥ 0), which the enclosure test of
//!   non-affine guards uses.
//! - [`bracket`]: Anderson–Björck (Illinois family) on any scalar function
//!   with a sign change, keeping a bracket to the end and returning both
//!   sides and their values, so the caller can estimate the zero inside the
//!   final bracket (unbiased) or take an exact zero where one was hit.

use crate::integration::dense::MAX_COEFFS;

/// Polynomial in θ, ascending coefficients, degree < 9.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GuardPoly {
    c: [f64; MAX_COEFFS + 1],
    deg: usize,
}

impl GuardPoly {
    /// A polynomial from ascending monomial coefficients (at most 9).
    pub(crate) fn from_monomials(c: &[f64]) -> Self {
        let mut acc = [0.0; MAX_COEFFS + 1];
        acc[..c.len()].copy_from_slice(c);
        let mut p = GuardPoly { c: acc, deg: c.len().saturating_sub(1) };
        p.trim();
        p
    }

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
        self.first_descent_from(0.0)
    }

    /// [`GuardPoly::first_descent`] on `[θ0, 1]`.
    pub(crate) fn first_descent_from(&self, th0: f64) -> Option<(f64, f64)> {
        let b = self.bernstein();
        let d = self.deg;
        if th0 <= 0.0 {
            return descent_in(&b[..=d], 0.0, 1.0, 0);
        }
        let (_, right) = split_at(&b[..=d], th0);
        descent_in(&right[..=d], th0, 1.0, 0)
    }

    /// The first point of [0, 1] where the polynomial is negative, to a
    /// relative 1e-6 (from the left: the polynomial is ≥ 0 before it);
    /// `None` if it never is.
    pub(crate) fn first_negative(&self) -> Option<f64> {
        if self.eval(0.0) < 0.0 {
            return Some(0.0);
        }
        let (mut lo, mut hi) = self.first_descent()?;
        if self.eval(hi) >= 0.0 || self.eval(hi).is_nan() {
            return Some(hi);
        }
        if self.eval(lo) < 0.0 {
            return Some(lo);
        }
        while hi - lo > 1e-6 * hi {
            let mid = 0.5 * (lo + hi);
            if self.eval(mid) < 0.0 { hi = mid } else { lo = mid }
        }
        Some(hi)
    }

    /// True if every Bernstein coefficient on [0, 1] is ≥ 0: then the
    /// polynomial is ≥ 0 on [0, 1] (a certificate; the converse fails near
    /// a double root, where the caller subdivides).
    pub(crate) fn bernstein_nonnegative(&self) -> bool {
        self.bernstein()[..=self.deg].iter().all(|&v| v >= 0.0)
    }

    /// Bernstein coefficients on [0, 1]:
    /// `b_i = Σ_{j ≤ i} C(i, j) / C(d, j) a_j`, the basis change a matrix
    /// per degree computed at compile time ([`MONOMIAL_TO_BERNSTEIN`]: no
    /// division at run time; the same numbers as dividing here).
    fn bernstein(&self) -> [f64; MAX_COEFFS + 1] {
        let d = self.deg;
        let m = &MONOMIAL_TO_BERNSTEIN[d];
        let mut b = [0.0; MAX_COEFFS + 1];
        for (i, bi) in b.iter_mut().enumerate().take(d + 1) {
            let mut v = 0.0;
            for (j, &mij) in m[i].iter().enumerate().take(i + 1) {
                v += mij * self.c[j];
            }
            *bi = v;
        }
        b
    }
}

/// de Casteljau subdivision of Bernstein coefficients at fraction `s`.
fn split_at(b: &[f64], s: f64) -> ([f64; MAX_COEFFS + 1], [f64; MAX_COEFFS + 1]) {
    let d = b.len() - 1;
    let mut left = [0.0; MAX_COEFFS + 1];
    let mut right = [0.0; MAX_COEFFS + 1];
    let mut w = [0.0; MAX_COEFFS + 1];
    w[..=d].copy_from_slice(b);
    for k in 0..=d {
        left[k] = w[0];
        right[d - k] = w[d - k];
        for j in 0..d - k {
            w[j] = (1.0 - s) * w[j] + s * w[j + 1];
        }
    }
    (left, right)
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

/// The monomial-to-Bernstein basis change on [0, 1] of each degree `d`:
/// `[d][i][j] = C(i, j) / C(d, j)` for `j ≤ i ≤ d` (0 elsewhere), rounded
/// once, as a division at run time would be.
static MONOMIAL_TO_BERNSTEIN: [[[f64; MAX_COEFFS + 1]; MAX_COEFFS + 1]; MAX_COEFFS + 1] = {
    let mut m = [[[0.0; MAX_COEFFS + 1]; MAX_COEFFS + 1]; MAX_COEFFS + 1];
    let mut d = 0;
    while d <= MAX_COEFFS {
        let mut i = 0;
        while i <= d {
            let mut j = 0;
            while j <= i {
                m[d][i][j] = BINOMIAL[i][j] / BINOMIAL[d][j];
                j += 1;
            }
            i += 1;
        }
        d += 1;
    }
    m
};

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
    // Starting exactly on the surface (b[0] = 0, after a restart there) and
    // moving to the other side at once: the descent is at `lo` itself.
    // Descartes' rule counts roots in the open interval only, so this case
    // is decided by the first nonzero coefficient.
    let starts_down = b[0] == 0.0 && b.iter().find(|&&v| v != 0.0).is_some_and(|&v| v < 0.0);
    if starts_down {
        if b[d] < 0.0 {
            return Some((lo, hi));
        }
        if depth >= 50 {
            return None;
        }
        let (left, right) = split_at(b, 0.5);
        let mid = 0.5 * (lo + hi);
        return descent_in(&left[..=d], lo, mid, depth + 1).or_else(|| descent_in(&right[..=d], mid, hi, depth + 1));
    }
    match variations(b) {
        0 => None,
        1 => (b[0] >= 0.0 && b[d] < 0.0).then_some((lo, hi)),
        _ if depth >= 50 => (b[0] >= 0.0 && b[d] < 0.0).then_some((lo, hi)),
        _ => {
            let (left, right) = split_at(b, 0.5);
            let mid = 0.5 * (lo + hi);
            descent_in(&left[..=d], lo, mid, depth + 1).or_else(|| {
                // the left piece ended on the positive side (or at zero)
                descent_in(&right[..=d], mid, hi, depth + 1)
            })
        }
    }
}

/// The result of bracketing: the last point still on the old side
/// (`g ≥ 0`) and the first on the new side (`g < 0`), with their values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Bracket {
    pub(crate) before: f64,
    pub(crate) after: f64,
    pub(crate) g_before: f64,
    pub(crate) g_after: f64,
    pub(crate) evals: usize,
}

impl Bracket {
    /// The zero: exact where `g` was found to be exactly zero (a guard
    /// zero at a representable time is reported at that time), otherwise
    /// the secant through the two final values, inside the bracket. Taking
    /// either end instead would bias every restart by up to the bracket
    /// width, always the same way.
    pub(crate) fn zero(&self) -> f64 {
        if self.g_before == 0.0 {
            return self.before;
        }
        let s = self.g_before / (self.g_before - self.g_after);
        if s.is_finite() {
            (self.before + s * (self.after - self.before)).clamp(self.before, self.after)
        } else {
            self.after
        }
    }
}

/// Anderson–Björck bracketing of the first point where `g` becomes negative
/// in `[a, b]`, given `g(a) ≥ 0 > g(b)` (g is the guard times the old
/// side), down to a bracket of width `tol(a, b)` (re-evaluated as the
/// bracket shrinks, so a tolerance relative to the event's time works).
/// `Err(c)` if `g(c)` is NaN.
pub(crate) fn bracket(
    mut a: f64,
    ga: f64,
    mut b: f64,
    gb: f64,
    tol: impl Fn(f64, f64) -> f64,
    mut g: impl FnMut(f64) -> f64,
) -> Result<Bracket, f64> {
    let mut evals = 0;
    // true values at the ends, and the (Anderson–Björck scaled) ones that
    // the secant uses
    let (mut va, mut vb) = (ga, gb);
    let (mut fa, mut fb) = (ga, gb);
    let mut last_side = 0i8; // which end moved last: -1 left, +1 right
    // the left end is an exact zero: one probe just past it decides
    // between an isolated zero and a plateau; a plateau's end is searched by
    // doubling steps from the left end (plateaus of rounding are a few ulp
    // long: halving the whole bracket would cost ~50 evaluations), then
    // halving once the bracket is that short
    let mut plateau = false;
    let mut step = 0.0;
    for it in 0..400 {
        let width = b - a;
        // a plateau's end is halved for down to a quarter of the tolerance:
        // either end of the final bracket may then be reported
        let tol = if plateau && va == 0.0 { 0.25 * tol(a, b) } else { tol(a, b) };
        if width <= tol {
            break;
        }
        // Secant of the scaled end values; bisect every 8th iteration, when
        // the secant falls outside, or when the left end is an exact zero
        // (a plateau of g = 0: its end is found by halving). When the secant
        // would move the same end again by less than the tolerance, step
        // just past it instead, to close the bracket from the other side.
        let mut c = if va == 0.0 && !plateau {
            plateau = true;
            step = tol;
            a + 0.5 * tol
        } else if va == 0.0 {
            let c = (a + step).min(0.5 * (a + b));
            step *= 2.0;
            c
        } else if it % 8 == 7 {
            0.5 * (a + b)
        } else {
            let s = b - fb * (b - a) / (fb - fa);
            if last_side == 1 && (b - s) < tol {
                b - 0.5 * tol
            } else if last_side == -1 && (s - a) < tol {
                a + 0.5 * tol
            } else {
                s
            }
        };
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
            if !(c > a && c < b) {
                break;
            }
        }
        let gc = g(c);
        evals += 1;
        if gc.is_nan() {
            return Err(c);
        }
        if gc < 0.0 {
            if last_side == 1 {
                let m = 1.0 - gc / fb;
                fa *= if m > 0.0 { m } else { 0.5 };
            }
            b = c;
            vb = gc;
            fb = gc;
            last_side = 1;
        } else {
            if last_side == -1 {
                let m = 1.0 - gc / fa.max(f64::MIN_POSITIVE);
                fb *= if m > 0.0 { m } else { 0.5 };
            }
            a = c;
            va = gc;
            fa = gc;
            last_side = -1;
        }
    }
    Ok(Bracket { before: a, after: b, g_before: va, g_after: vb, evals })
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
                let direct = 0.1 + crate::integration::dense::nested_eval(th, r[..k].iter().copied());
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
        let br = bracket(a, g(a), b, g(b), |_, _| 4.0 * f64::EPSILON, g).unwrap();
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
            let br = bracket(a, f(a), b, f(b), |_, _| 4.0 * f64::EPSILON, f).unwrap();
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
        let br = bracket(0.0, g(0.0), 1.0, g(1.0), |_, _| 4.0 * f64::EPSILON, g).unwrap();
        assert!(g(br.before) >= 0.0 && g(br.after) < 0.0);
        assert!(br.after - br.before <= 4.0 * f64::EPSILON);
        // the root lies in the bracket, 4 ulp wide
        assert!(br.before <= root + f64::EPSILON && br.after >= root - f64::EPSILON);
        assert!(br.evals < 20, "{} evaluations: {br:?}", br.evals);
    }
}

#[cfg(test)]
mod more_tests {
    use super::*;

    #[test]
    fn exact_zero_at_a_representable_point_is_returned_exactly() {
        // g = 7 − t on [5, 9]: the secant lands on 7 exactly
        let g = |t: f64| 7.0 - t;
        let br = bracket(5.0, g(5.0), 9.0, g(9.0), |_, _| 4.0 * f64::EPSILON * 9.0, g).unwrap();
        assert_eq!(br.zero(), 7.0, "{br:?}");
    }

    #[test]
    fn plateau_end_is_located_to_the_tolerance() {
        // zero on [0.25, 0.5], negative after
        let g = |t: f64| {
            if t < 0.25 {
                0.25 - t
            } else if t <= 0.5 {
                0.0
            } else {
                0.5 - t
            }
        };
        let br = bracket(0.0, g(0.0), 1.0, g(1.0), |_, _| 4.0 * f64::EPSILON, g).unwrap();
        assert!((br.zero() - 0.5).abs() <= 4.0 * f64::EPSILON, "{br:?}");
    }

    #[test]
    fn nan_inside_is_reported() {
        let g = |t: f64| if t > 0.3 && t < 0.6 { f64::NAN } else { 0.5 - t };
        assert!(bracket(0.0, 0.5, 1.0, -0.5, |_, _| 4.0 * f64::EPSILON, g).is_err());
    }

    #[test]
    fn descent_from_an_inner_start_skips_earlier_roots() {
        // (θ − 0.2)(θ − 0.6): falls through 0.2... no: positive, negative on
        // (0.2, 0.6), positive; from θ0 = 0.7 there is no descent
        let p = GuardPoly::from_monomials(&[0.12, -0.8, 1.0]);
        assert!(p.first_descent().is_some());
        assert_eq!(p.first_descent_from(0.7), None);
        let (a, b) = p.first_descent_from(0.1).unwrap();
        assert!(a <= 0.2 && (0.2..0.6).contains(&b));
    }

    /// The compile-time basis change holds the run-time quotients
    /// exactly (so the Bernstein coefficients are those of dividing here).
    #[test]
    fn basis_change_table_is_the_quotients() {
        for d in 0..=MAX_COEFFS {
            for i in 0..=d {
                for j in 0..=i {
                    let q = std::hint::black_box(BINOMIAL[i][j]) / std::hint::black_box(BINOMIAL[d][j]);
                    assert_eq!(MONOMIAL_TO_BERNSTEIN[d][i][j].to_bits(), q.to_bits(), "{d} {i} {j}");
                }
            }
        }
    }

    #[test]
    fn bernstein_certificate() {
        assert!(GuardPoly::from_monomials(&[1.0, -1.0, 0.5]).bernstein_nonnegative());
        assert!(!GuardPoly::from_monomials(&[0.1, -1.0, 1.0]).bernstein_nonnegative());
    }
}

#[cfg(test)]
mod plateau_tests {
    use super::*;

    /// A rounding plateau (g exactly 0 over a few ulp) at the far end of a
    /// wide bracket: found by doubling, not by halving the whole bracket.
    #[test]
    fn short_plateau_in_a_wide_bracket_is_cheap() {
        let z = 0.381_407_663_821_796_3;
        let g = |t: f64| if (t - z).abs() <= 4.0 * f64::EPSILON { 0.0 } else { z - t };
        let br = bracket(0.0, g(0.0), 0.5, g(0.5), |_, _| 1e-13, g).unwrap();
        assert!(br.before <= z + 4.0 * f64::EPSILON + 1e-13 && br.after >= z + 4.0 * f64::EPSILON - 1e-13, "{br:?}");
        assert!(br.evals <= 20, "{} evaluations: {br:?}", br.evals);
    }
}
