//! A 4-stage, L-stable Rosenbrock method of order 4 with an embedded
//! order-3 estimate (Hairer & Wanner, *Solving ODEs II*, §IV.7, the "ROS4"
//! coefficients as tabulated in KPP's Rosenbrock integrators), for the
//! regularized (stiff) reference: `tanh(v/ε)` friction has a Jacobian of
//! about −Fc/(m ε) at v = 0.
//!
//! Each step: the Jacobian `J` from the model (`Model::jacobian`) or by
//! forward differences (n RHS evaluations), reused when a rejected step is
//! retried from the same point, and `∂f/∂t` (1 evaluation), one LU of `G = I/(hγ) − J`, three stage evaluations
//! (the fourth reuses the third), and `f(t + h, x_new)` after acceptance
//! (the next step's first stage). Dense output: cubic Hermite from the end
//! values and derivatives (third order).
//!
//! Stage i: `G K_i = f(t + α_i h, x + Σ a_ij K_j) + Σ c_ij K_j / h + h γ_i ∂f/∂t`;
//! `x_new = x + Σ m_i K_i`, error `Σ e_i K_i`.

use nalgebra::{DefaultAllocator, Dim, OMatrix, allocator::Allocator};

use super::{Field, Method, Scheme, Step, Tolerances, rms_error, work};
use crate::model::{Model, State};

const GAMMA: f64 = 0.572_82;
const A21: f64 = 2.0;
const A31: f64 = 0.186_794_363_780_392_2e1;
const A32: f64 = 0.234_444_971_139_915_6;
const C21: f64 = -0.713_761_503_641_231e1;
const C31: f64 = 0.258_070_808_795_145_7e1;
const C32: f64 = 0.651_595_007_644_797_5;
const C41: f64 = -0.213_714_899_438_253_4e1;
const C42: f64 = -0.321_466_969_123_762_6;
const C43: f64 = -0.694_974_250_178_177_9;
const M1: f64 = 0.225_557_007_341_873_5e1;
const M2: f64 = 0.287_049_326_218_679_2;
const M3: f64 = 0.435_317_943_184_018;
const M4: f64 = 0.109_350_225_240_916_3e1;
const E1: f64 = -0.281_543_193_214_115_5;
const E2: f64 = -0.727_619_912_493_892e-1;
const E3: f64 = -0.108_219_620_149_531_1;
const E4: f64 = -0.109_350_225_240_916_3e1;
const ALPHA2: f64 = 0.114_564e1;
const ALPHA3: f64 = 0.655_216_863_815_59;
const GAMMA1: f64 = 0.572_82;
const GAMMA2: f64 = -0.176_919_389_131_923_3e1;
const GAMMA3: f64 = 0.759_263_343_792_048_2;
const GAMMA4: f64 = -0.104_902_108_710_045;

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

/// Rosenbrock work space: the Jacobian, the iteration matrix, stages.
pub(crate) struct Ros4<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    jac: OMatrix<f64, N, N>,
    /// LU factors of G (in place) and the row permutation.
    lu: OMatrix<f64, N, N>,
    piv: Vec<usize>,
    dfdt: State<N>,
    /// Where the Jacobian was taken (reused on a retry from there).
    jac_at: Option<(f64, State<N>)>,
    k: [State<N>; 4],
    y: State<N>,
    fy: State<N>,
    rhs: State<N>,
    /// The first non-finite entry `(row, column)` of the current Jacobian
    /// (the model's own, or a difference quotient of finite fields).
    bad_jacobian: Option<(usize, usize)>,
    pub(crate) jacobians: usize,
    pub(crate) factorizations: usize,
}

impl<N: Dim> Ros4<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    fn jacobian<M: Model<N = N>>(&mut self, f: &mut Field<'_, M>, t: f64, x: &State<N>, f0: &State<N>) {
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
        self.jac_at = Some((t, x.clone()));
    }
}

impl<N: Dim> Scheme<N> for Ros4<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    const METHOD: Method = Method::Ros4;
    const ADAPTIVE: bool = true;
    const CONTROL_ORDER: f64 = 4.0;
    // rodas.f: fac1 = 0.2, fac2 = 6, no PI term
    const CONTROLLER: (f64, f64, f64) = (0.2, 6.0, 0.0);

    fn new(n: N) -> Self {
        let [dfdt, y, fy, rhs] = work(n);
        Ros4 {
            jac: OMatrix::<f64, N, N>::zeros_generic(n, n),
            lu: OMatrix::<f64, N, N>::zeros_generic(n, n),
            piv: vec![0; n.value()],
            dfdt,
            jac_at: None,
            bad_jacobian: None,
            k: work(n),
            y,
            fy,
            rhs,
            jacobians: 0,
            factorizations: 0,
        }
    }

    fn attempt<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, N>,
        tol: &Tolerances,
        x_new: &mut State<N>,
    ) -> f64 {
        let Step { t, h, x, f0 } = from;
        self.jacobian(f, t, x, f0);
        let n = x.len();
        self.lu.copy_from(&self.jac);
        self.lu.neg_mut();
        for i in 0..n {
            self.lu[(i, i)] += 1.0 / (h * GAMMA);
        }
        self.factorizations += 1;
        if !lu_factor(&mut self.lu, &mut self.piv) {
            return f64::NAN;
        }
        let (lu, piv) = (&self.lu, &self.piv);
        let solve = |rhs: &mut State<N>| {
            lu_solve(lu, piv, rhs);
            rhs.iter().all(|v| v.is_finite())
        };

        // stage 1
        for i in 0..n {
            self.rhs[i] = f0[i] + h * GAMMA1 * self.dfdt[i];
        }
        if !solve(&mut self.rhs) {
            return f64::NAN;
        }
        self.k[0].copy_from(&self.rhs);
        // stage 2
        for i in 0..n {
            self.y[i] = x[i] + A21 * self.k[0][i];
        }
        f.eval(t + ALPHA2 * h, &self.y, &mut self.fy);
        for i in 0..n {
            self.rhs[i] = self.fy[i] + C21 / h * self.k[0][i] + h * GAMMA2 * self.dfdt[i];
        }
        if !solve(&mut self.rhs) {
            return f64::NAN;
        }
        self.k[1].copy_from(&self.rhs);
        // stage 3
        for i in 0..n {
            self.y[i] = x[i] + A31 * self.k[0][i] + A32 * self.k[1][i];
        }
        f.eval(t + ALPHA3 * h, &self.y, &mut self.fy);
        for i in 0..n {
            self.rhs[i] = self.fy[i] + (C31 * self.k[0][i] + C32 * self.k[1][i]) / h + h * GAMMA3 * self.dfdt[i];
        }
        if !solve(&mut self.rhs) {
            return f64::NAN;
        }
        self.k[2].copy_from(&self.rhs);
        // stage 4: same point as stage 3, so its f is reused
        for i in 0..n {
            self.rhs[i] = self.fy[i]
                + (C41 * self.k[0][i] + C42 * self.k[1][i] + C43 * self.k[2][i]) / h
                + h * GAMMA4 * self.dfdt[i];
        }
        if !solve(&mut self.rhs) {
            return f64::NAN;
        }
        self.k[3].copy_from(&self.rhs);

        let k = &self.k;
        for i in 0..n {
            x_new[i] = x[i] + M1 * k[0][i] + M2 * k[1][i] + M3 * k[2][i] + M4 * k[3][i];
        }
        rms_error(tol, x, x_new, |i| E1 * k[0][i] + E2 * k[1][i] + E3 * k[2][i] + E4 * k[3][i])
    }

    fn linear_algebra(&self) -> (usize, usize) {
        (self.jacobians, self.factorizations)
    }

    fn non_finite_jacobian(&self) -> Option<(usize, usize)> {
        self.bad_jacobian
    }
}
