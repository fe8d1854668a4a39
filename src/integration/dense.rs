//! Dense output of one accepted step.
//!
//! All methods here share Hairer's nested form of the continuous extension:
//! with θ = (t − t0)/h and θ₁ = 1 − θ,
//!
//! ```text
//! x(θ) = r0 + θ(r1 + θ₁(r2 + θ(r3 + θ₁(r4 + ...))))
//! ```
//!
//! RK4 uses it with 4 coefficients (cubic Hermite), Dormand–Prince 5(4) with
//! 5 (quartic), DOP853 with 8 (degree 7). One evaluator serves them all, and
//! the event engine can expand the same coefficients into a polynomial in θ.

use nalgebra::{DefaultAllocator, Dim, U1, allocator::Allocator};

use crate::model::State;

/// Largest number of nested coefficients of any method (DOP853).
pub(crate) const MAX_COEFFS: usize = 8;

/// The interpolant of one accepted step `[t0, t0 + h]`.
#[derive(Debug, Clone)]
pub(crate) struct DenseStep<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    pub(crate) t0: f64,
    pub(crate) h: f64,
    pub(crate) len: usize,
    pub(crate) r: Vec<State<N>>,
}

impl<N: Dim> DenseStep<N>
where
    DefaultAllocator: Allocator<N>,
{
    pub(crate) fn new(n: N) -> Self {
        DenseStep { t0: 0.0, h: 0.0, len: 0, r: (0..MAX_COEFFS).map(|_| State::<N>::zeros_generic(n, U1)).collect() }
    }

    /// Start of the step.
    pub(crate) fn t_start(&self) -> f64 {
        self.t0
    }

    /// End of the step.
    pub(crate) fn t_end(&self) -> f64 {
        self.t0 + self.h
    }

    /// Number of nested coefficients (polynomial degree + 1).
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// The nested coefficients `r0, r1, ...` (see the module docs).
    pub(crate) fn coefficients(&self) -> &[State<N>] {
        &self.r[..self.len]
    }

    /// Step fraction of `t`.
    #[inline]
    pub(crate) fn theta(&self, t: f64) -> f64 {
        (t - self.t0) / self.h
    }

    /// Evaluate the interpolant at `t` (meant for `t` inside the step;
    /// outside it extrapolates).
    pub(crate) fn eval_into(&self, t: f64, out: &mut State<N>) {
        let th = self.theta(t);
        let r = &self.r[..self.len];
        for (i, o) in out.as_mut_slice().iter_mut().enumerate() {
            *o = nested_eval(th, r.iter().map(|c| c[i]));
        }
    }

    /// Evaluate the interpolant at the step fraction `θ ∈ [0, 1]` (finer
    /// than `t` far from the origin: the event engine locates zeros in θ).
    pub(crate) fn eval_theta_into(&self, th: f64, out: &mut State<N>) {
        let r = &self.r[..self.len];
        for (i, o) in out.as_mut_slice().iter_mut().enumerate() {
            *o = nested_eval(th, r.iter().map(|c| c[i]));
        }
    }

    /// Component `i` of the interpolant at the step fraction `θ` (what
    /// [`DenseStep::eval_theta_into`] writes there).
    #[inline]
    pub(crate) fn component_theta(&self, th: f64, i: usize) -> f64 {
        nested_eval(th, self.r[..self.len].iter().map(|c| c[i]))
    }

    /// Evaluate the interpolant at `t`.
    pub(crate) fn eval(&self, t: f64) -> State<N> {
        let mut out = self.r[0].clone();
        self.eval_into(t, &mut out);
        out
    }

    /// Copy of the coefficients as one flat row-major block
    /// (coefficient-major), for storing the step in a solution.
    pub(crate) fn append_to(&self, out: &mut Vec<f64>) {
        for c in &self.r[..self.len] {
            out.extend_from_slice(c.as_slice());
        }
    }
}

/// Evaluate the nested form at θ from the coefficients of one component
/// (given in order r0, r1, ...). Horner from the inside out: the bracket of
/// `r_j` is multiplied by θ for odd j and by 1 − θ for even j.
#[inline]
pub(crate) fn nested_eval(theta: f64, coeffs: impl DoubleEndedIterator<Item = f64> + ExactSizeIterator) -> f64 {
    let th1 = 1.0 - theta;
    let k = coeffs.len();
    let mut acc = 0.0;
    for (j, c) in coeffs.enumerate().rev() {
        if j + 1 == k {
            acc = c;
        } else {
            // acc currently holds the bracket of r_{j+1}
            let m = if (j + 1) % 2 == 1 { theta } else { th1 };
            acc = c + m * acc;
        }
    }
    acc
}

/// Evaluate the nested form from a flat slice of `k` coefficients of
/// stride `n` (component `i`).
#[inline]
pub(crate) fn nested_eval_strided(theta: f64, data: &[f64], k: usize, n: usize, i: usize) -> f64 {
    nested_eval(theta, (0..k).map(|j| data[j * n + i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_form_is_hermite_for_four_coefficients() {
        // x(θ) = θ² on [0,1]: x0 = 0, x1 = 1, x'(0) = 0, x'(1) = 2 (h = 1).
        let (x0, x1, f0, f1) = (0.0, 1.0, 0.0, 2.0);
        let r1 = x1 - x0;
        let r2 = f0 - r1;
        let r3 = r1 - f1 - r2;
        for &th in &[0.0, 0.25, 0.5, 0.9, 1.0] {
            let v = nested_eval(th, [x0, r1, r2, r3].into_iter());
            assert!((v - th * th).abs() < 1e-15, "θ = {th}: {v}");
        }
    }
}
