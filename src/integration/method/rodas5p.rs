//! `Rodas5P` (Steinebach 2023): an 8-stage, L-stable, stiffly accurate
//! Rosenbrock method of order 5 with an embedded order-4 estimate and an
//! order-4 dense output, the coefficients as in OrdinaryDiffEq.jl's
//! `Rodas5PTableau` (G. Steinebach, *Construction of Rosenbrock–Wanner
//! method `Rodas5P` and numerical benchmarks within the Julia Differential
//! Equations package*, BIT Numer. Math. 63, 27 (2023)).
//!
//! Stage i (the same form as [`Ros4`](super::Ros4)):
//! `G K_i = f(t + α_i h, x + Σ_j a_ij K_j) + Σ_j c_ij K_j / h + h γ_i ∂f/∂t`
//! with `G = I/(hγ) − J`. The last three stages sit at `t + h`, and each
//! row of `a` is the one before plus the last stage's increment: the
//! solution is `x_new = x + Σ_j a_8j K_j + K_8` (the 8th stage's point plus
//! its increment), the embedded order-4 solution the 8th stage's point
//! itself (the 7th stage's point plus `K_7`). Both are stiffly accurate
//! (each a stage point plus a full increment, as in Rodas), and the error
//! estimate is their difference, `K_8`.
//!
//! Each step: the Jacobian and `∂f/∂t` through the shared
//! [`Linearization`] (the model's Jacobian or n forward differences, kept
//! on a retry from the same point), one LU, 7 stage evaluations (the first
//! stage uses `f(t, x)`), and `f(t + h, x_new)` after acceptance (the next
//! step's first stage; no stage sits at `x_new`). Dense output: the
//! method's own order-4 interpolant from the stages, free.

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use super::rosenbrock::Linearization;
use super::{Field, Method, Scheme, Step, Tolerances, rms_error, work};
use crate::integration::dense::DenseStep;
use crate::model::{Model, State};

/// Number of stages.
const S: usize = 8;

/// γ, the diagonal of the method (`G = I/(hγ) − J`).
const GAMMA: f64 = 0.21193756319429014;
/// `a_ij` (Julia's `RODAS5PA`, lower triangle): stage `i` is evaluated at
/// `x + Σ_j a_ij K_j`. Row 8 plus `K_8` is the solution (stiffly accurate).
const A: [[f64; 7]; 8] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [2.849394379747939, 0.45842242204463923, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-6.954028509809101, 2.489845061869568, -10.358996098473584, 0.0, 0.0, 0.0, 0.0],
    [2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641, 0.0, 0.0, 0.0],
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946, 0.0, 0.0],
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946, 1.0, 0.0],
    [-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256, 0.030198172008377946, 1.0, 1.0],
];
/// `c_ij` (Julia's `RODAS5PC`): stage `i` adds `Σ_j c_ij K_j / h` to its right-hand side.
const C: [[f64; 7]; 8] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-14.155112264123755, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [-17.97296035885952, -2.859693295451294, 0.0, 0.0, 0.0, 0.0, 0.0],
    [147.12150275711716, -1.41221402718213, 71.68940251302358, 0.0, 0.0, 0.0, 0.0],
    [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306, 0.0, 0.0, 0.0],
    [24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125, -0.6610691825249471, 0.0, 0.0],
    [
        30.91273214028599,
        -3.1208243349937974,
        77.79954646070892,
        34.28646028294783,
        -19.097331116725623,
        -28.087943162872662,
        0.0,
    ],
    [
        37.80277123390563,
        -3.2571969029072276,
        112.26918849496327,
        66.9347231244047,
        -40.06618937091002,
        -54.66780262877968,
        -9.48861652309627,
    ],
];
/// `α_i` (Julia's `RODAS5Pc`): stage `i` at `t + α_i h`.
const ALPHA: [f64; 8] =
    [0.0, 0.6358126895828704, 0.4095798393397535, 0.9769306725060716, 0.4288403609558664, 1.0, 1.0, 1.0];
/// `γ_i = Σ_j γ_ij` (Julia's `RODAS5Pd`): the `h γ_i ∂f/∂t` term of stage `i`.
const D: [f64; 8] = [
    0.21193756319429014,
    -0.42387512638858027,
    -0.3384627126235924,
    1.8046452872882734,
    2.325825639765069,
    0.0,
    0.0,
    0.0,
];
/// Dense output (Julia's `RODAS5PH`): `k_j = Σ_i H[j][i] K_i`, and
/// `x(θ) = (1 − θ) x0 + θ (x1 + (1 − θ)(k_1 + θ (k_2 + θ k_3)))`.
const H: [[f64; 8]; 3] = [
    [
        25.948786856663858,
        -2.5579724845846235,
        10.433815404888879,
        -2.3679251022685204,
        0.524948541321073,
        1.1241088310450404,
        0.4272876194431874,
        -0.17202221070155493,
    ],
    [
        -9.91568850695171,
        -0.9689944594115154,
        3.0438037242978453,
        -24.495224566215796,
        20.176138334709044,
        15.98066361424651,
        -6.789040303419874,
        -6.710236069923372,
    ],
    [
        11.419903575922262,
        2.8879645146136994,
        72.92137995996029,
        80.12511834622643,
        -52.072871366152654,
        -59.78993625266729,
        -0.15582684282751913,
        4.883087185713722,
    ],
];

/// `Rodas5P`'s work space: the shared [`Linearization`] and the 8 stages of
/// the last attempt (the dense output of an accepted step is built from
/// them).
pub(crate) struct Rodas5P<N: Dim>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    lin: Linearization<N>,
    k: [State<N>; S],
    y: State<N>,
    fy: State<N>,
}

impl<N: Dim> Scheme<N> for Rodas5P<N>
where
    DefaultAllocator: Allocator<N> + Allocator<N, N>,
{
    const METHOD: Method = Method::Rodas5P;
    const ADAPTIVE: bool = true;
    // the estimate K_8 is O(h^5) (5th order against the embedded 4th)
    const CONTROL_ORDER: f64 = 5.0;
    // as Ros4 (rodas.f: fac1 = 0.2, fac2 = 6, no PI term)
    const CONTROLLER: (f64, f64, f64) = (0.2, 6.0, 0.0);
    // the interpolant's slope at θ = 0 is Δ + k_1, not h·f0 (see `dense`)
    const DENSE_STARTS_WITH_FIELD: bool = false;

    fn new(n: N) -> Self {
        let [y, fy] = work(n);
        Rodas5P { lin: Linearization::new(n), k: work(n), y, fy }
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
        if !self.lin.factor(h * GAMMA) {
            return f64::NAN;
        }
        let n = x.len();
        for s in 0..S {
            let (done, rest) = self.k.split_at_mut(s);
            let ks = &mut rest[0];
            if s == 0 {
                ks.copy_from(f0);
            } else {
                // the stage's point x + Σ a_sj K_j, then its field
                self.y.copy_from(x);
                for (j, kj) in done.iter().enumerate() {
                    let a = A[s][j];
                    if a != 0.0 {
                        self.y.axpy(a, kj, 1.0);
                    }
                }
                f.eval(t + ALPHA[s] * h, &self.y, &mut self.fy);
                ks.copy_from(&self.fy);
                for (j, kj) in done.iter().enumerate() {
                    ks.axpy(C[s][j] / h, kj, 1.0);
                }
            }
            if D[s] != 0.0 {
                ks.axpy(h * D[s], &self.lin.dfdt, 1.0);
            }
            if !self.lin.solve(ks) {
                return f64::NAN;
            }
        }
        // x_new = (the 8th stage's point) + K_8; the error is K_8
        let k8 = &self.k[S - 1];
        for i in 0..n {
            x_new[i] = self.y[i] + k8[i];
        }
        rms_error(tol, x, x_new, |i| k8[i])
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

    /// The order-4 interpolant of `Rodas5P` in the nested form of
    /// [`DenseStep`]: with `Δ = x_new − x` and `k_j = Σ_i H[j][i] K_i`,
    /// `x(θ) = x + θΔ + θ(1 − θ)(k_1 + θ k_2 + θ² k_3)`, i.e.
    /// `r0 = x`, `r1 = Δ`, `r2 = k_1`, `r3 = k_2 + k_3`, `r4 = −k_3`
    /// (`θ r3 + θ(1 − θ) r4 = θ k_2 + θ² k_3`). Free: no evaluation.
    fn dense<M: Model<N = N>>(
        &mut self,
        _f: &mut Field<'_, M>,
        from: Step<'_, N>,
        (x_new, _f_new): (&State<N>, &State<N>),
        out: &mut DenseStep<N>,
    ) {
        let Step { t, h, x, .. } = from;
        out.t0 = t;
        out.h = h;
        out.len = 5;
        let k = &self.k;
        for i in 0..x.len() {
            let mut d = [0.0; 3];
            for (dj, hj) in d.iter_mut().zip(&H) {
                *dj = (0..S).map(|s| hj[s] * k[s][i]).sum();
            }
            out.r[0][i] = x[i];
            out.r[1][i] = x_new[i] - x[i];
            out.r[2][i] = d[0];
            out.r[3][i] = d[1] + d[2];
            out.r[4][i] = -d[2];
        }
    }
}
