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

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use super::rosenbrock::Linearization;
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

/// Ros4's work space: the shared [`Linearization`] and the stages.
pub(crate) struct Ros4<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    lin: Linearization<N>,
    k: [State<N>; 4],
    y: State<N>,
    fy: State<N>,
    rhs: State<N>,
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
        let [y, fy, rhs] = work(n);
        Ros4 { lin: Linearization::new(n), k: work(n), y, fy, rhs }
    }

    fn attempt<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, N>,
        tol: &Tolerances,
        x_new: &mut State<N>,
    ) -> f64 {
        let Step { t, h, x, f0 } = from;
        self.lin.jacobian(f, t, x, f0);
        let n = x.len();
        if !self.lin.factor(h * GAMMA) {
            return f64::NAN;
        }
        let lin = &self.lin;
        let solve = |rhs: &mut State<N>| lin.solve(rhs);

        // stage 1
        for i in 0..n {
            self.rhs[i] = f0[i] + h * GAMMA1 * lin.dfdt[i];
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
            self.rhs[i] = self.fy[i] + C21 / h * self.k[0][i] + h * GAMMA2 * lin.dfdt[i];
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
            self.rhs[i] = self.fy[i] + (C31 * self.k[0][i] + C32 * self.k[1][i]) / h + h * GAMMA3 * lin.dfdt[i];
        }
        if !solve(&mut self.rhs) {
            return f64::NAN;
        }
        self.k[2].copy_from(&self.rhs);
        // stage 4: same point as stage 3, so its f is reused
        for i in 0..n {
            self.rhs[i] = self.fy[i]
                + (C41 * self.k[0][i] + C42 * self.k[1][i] + C43 * self.k[2][i]) / h
                + h * GAMMA4 * lin.dfdt[i];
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
        (self.lin.jacobians, self.lin.factorizations)
    }

    fn forget(&mut self) {
        self.lin.forget();
    }

    fn non_finite_jacobian(&self) -> Option<(usize, usize)> {
        self.lin.bad_jacobian
    }
}
