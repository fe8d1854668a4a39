//! What every Rosenbrock method here shares: the Jacobian (the model's own,
//! or forward differences), `∂f/∂t`, the iteration matrix
//! `G = I/(hγ) − J` and its LU factors, and the counters behind
//! [`Stats::jacobians`](crate::Stats) and `factorizations`.
//!
//! A method ([`Ros4`](super::Ros4), [`Rodas5P`](super::Rodas5P)) owns one
//! [`Linearization`] and its stage vectors; per step it calls
//! [`Linearization::jacobian`], [`Linearization::factor`] with its `hγ`,
//! then [`Linearization::solve`] once per stage.

use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

use super::{Field, work};
use crate::model::{Model, State};

/// LU with partial pivoting in place (`piv[k]` is the row swapped into k).
/// Written out rather than nalgebra's `lu()` so that the method needs no
/// bounds beyond `Allocator<N, N>` on the dimension. False if singular.
fn lu_factor<N: Dim>(a: &mut OMatrix<f64, N, N>, piv: &mut [usize]) -> bool
where
    DefaultAllocator: Allocator<N, N>,
{
    let n = a.nrows();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| a[(i, k)].abs().total_cmp(&a[(j, k)].abs())).unwrap_or(k);
        piv[k] = p;
        if a[(p, k)] == 0.0 || !a[(p, k)].is_finite() {
            return false;
        }
        if p != k {
            a.swap_rows(p, k);
        }
        let d = a[(k, k)];
        for i in k + 1..n {
            let l = a[(i, k)] / d;
            a[(i, k)] = l;
            if l != 0.0 {
                for j in k + 1..n {
                    let v = a[(k, j)];
                    a[(i, j)] -= l * v;
                }
            }
        }
    }
    true
}

/// Solve with the factors of [`lu_factor`], in place.
fn lu_solve<N: Dim>(a: &OMatrix<f64, N, N>, piv: &[usize], b: &mut State<N>)
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    let n = a.nrows();
    for (k, &p) in piv.iter().enumerate().take(n) {
        b.swap_rows(k, p);
    }
    for i in 0..n {
        let mut v = b[i];
        for j in 0..i {
            v -= a[(i, j)] * b[j];
        }
        b[i] = v;
    }
    for i in (0..n).rev() {
        let mut v = b[i];
        for j in i + 1..n {
            v -= a[(i, j)] * b[j];
        }
        b[i] = v / a[(i, i)];
    }
}

/// The linear algebra of one Rosenbrock run: the Jacobian, `∂f/∂t`, the LU
/// factors of `G`, and two scratch vectors for the difference quotients.
pub(crate) struct Linearization<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    jac: OMatrix<f64, N, N>,
    /// LU factors of G (in place) and the row permutation.
    lu: OMatrix<f64, N, N>,
    piv: Vec<usize>,
    /// `∂f/∂t` at the point of the Jacobian (forward difference).
    pub(crate) dfdt: State<N>,
    /// Where the Jacobian was taken (reused on a retry from there).
    jac_at: Option<(f64, State<N>)>,
    y: State<N>,
    fy: State<N>,
    /// The first non-finite entry `(row, column)` of the current Jacobian
    /// (the model's own, or a difference quotient of finite fields).
    pub(crate) bad_jacobian: Option<(usize, usize)>,
    pub(crate) jacobians: usize,
    pub(crate) factorizations: usize,
}

impl<N: Dim> Linearization<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    /// Zero matrices and vectors of dimension `n` (once per run).
    pub(crate) fn new(n: N) -> Self {
        let [dfdt, y, fy] = work(n);
        Linearization {
            jac: OMatrix::<f64, N, N>::zeros_generic(n, n),
            lu: OMatrix::<f64, N, N>::zeros_generic(n, n),
            piv: vec![0; n.value()],
            dfdt,
            jac_at: None,
            y,
            fy,
            bad_jacobian: None,
            jacobians: 0,
            factorizations: 0,
        }
    }

    /// `J = ∂f/∂x` and `∂f/∂t` at `(t, x)` with `f0 = f(t, x)`: the model's
    /// Jacobian when it gives one, else forward differences (n evaluations),
    /// and `∂f/∂t` by one forward difference. Kept when a rejected step is
    /// retried from the same point.
    pub(crate) fn jacobian<M: Model<N = N>>(&mut self, f: &mut Field<'_, M>, t: f64, x: &State<N>, f0: &State<N>) {
        if let Some((tj, xj)) = &self.jac_at {
            if *tj == t && xj == x {
                return;
            }
        }
        self.jacobians += 1;
        let n = x.len();
        let analytic = f.jacobian(t, x, &mut self.jac);
        self.y.copy_from(x);
        // a non-finite field at a perturbed state is the field's fault
        // (a non-finite derivative); anything else non-finite in J is J's
        let mut field_fault = false;
        for j in (0..n).filter(|_| !analytic) {
            let delta = (f64::EPSILON * x[j].abs().max(1e-5)).sqrt();
            self.y[j] = x[j] + delta;
            f.eval(t, &self.y, &mut self.fy);
            field_fault |= self.fy.iter().any(|v| !v.is_finite());
            for i in 0..n {
                self.jac[(i, j)] = (self.fy[i] - f0[i]) / delta;
            }
            self.y[j] = x[j];
        }
        self.bad_jacobian = if field_fault {
            None
        } else {
            (0..n).flat_map(|j| (0..n).map(move |i| (i, j))).find(|&(i, j)| !self.jac[(i, j)].is_finite())
        };
        let dt = (f64::EPSILON * t.abs().max(1e-5)).sqrt();
        f.eval(t + dt, x, &mut self.fy);
        for i in 0..n {
            self.dfdt[i] = (self.fy[i] - f0[i]) / dt;
        }
        match &mut self.jac_at {
            Some((tj, xj)) => {
                *tj = t;
                xj.copy_from(x);
            }
            None => self.jac_at = Some((t, x.clone())),
        }
    }

    /// Factor `G = I/(hγ) − J` (one LU, counted). False if singular.
    pub(crate) fn factor(&mut self, h_gamma: f64) -> bool {
        let n = self.jac.nrows();
        self.lu.copy_from(&self.jac);
        self.lu.neg_mut();
        for i in 0..n {
            self.lu[(i, i)] += 1.0 / h_gamma;
        }
        self.factorizations += 1;
        lu_factor(&mut self.lu, &mut self.piv)
    }

    /// `rhs ← G⁻¹ rhs` with the last factors; false if the result is not
    /// finite.
    pub(crate) fn solve(&self, rhs: &mut State<N>) -> bool {
        lu_solve(&self.lu, &self.piv, rhs);
        rhs.iter().all(|v| v.is_finite())
    }
}
