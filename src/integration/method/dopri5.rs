//! Dormand–Prince 5(4) with FSAL (the pair behind ode45 and scipy's RK45).
//!
//! Coefficients: Dormand & Prince (1980); dense output: the 4th-order
//! continuous extension of Hairer, Nørsett & Wanner, *Solving ODEs I*,
//! §II.6 (the `d` coefficients of Hairer's `dopri5.f`). Error scale and
//! norm as in `dopri5.f`: RMS of `err_i / (atol_i + rtol_i·max|x|)`.

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use super::{Field, Method, Scheme, Step, Tolerances, combine, hermite_dense, rms_error, weighted_sum, work};
use crate::integration::dense::DenseStep;
use crate::model::{Model, State};

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;

const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// Row 7 is the 5th-order solution (FSAL: k7 = f(t + h, x_new)).
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;

// b − b̂: the embedded 4th-order error estimate.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

// Dense output (Shampine's quartic, in Hairer's nested form).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Dormand–Prince 5(4) work space: stages k2..k7 and one stage point.
pub(crate) struct Dopri5<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    k2: State<N>,
    k3: State<N>,
    k4: State<N>,
    k5: State<N>,
    k6: State<N>,
    k7: State<N>,
    y: State<N>,
}

impl<N: Dim> Scheme<N> for Dopri5<N>
where
    DefaultAllocator: Allocator<N>,
{
    const METHOD: Method = Method::Dopri5;
    const ADAPTIVE: bool = true;
    const CONTROL_ORDER: f64 = 5.0;
    // dopri5.f: fac1 = 0.2, fac2 = 10, beta = 0.04.
    const CONTROLLER: (f64, f64, f64) = (0.2, 10.0, 0.04);

    fn new(n: N) -> Self {
        let [k2, k3, k4, k5, k6, k7, y] = work(n);
        Dopri5 { k2, k3, k4, k5, k6, k7, y }
    }

    fn attempt<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, N>,
        tol: &Tolerances,
        x_new: &mut State<N>,
    ) -> f64 {
        let Step { t, h, x, f0: k1 } = from;
        combine(&mut self.y, x, h, [(A21, k1)]);
        f.eval(t + C2 * h, &self.y, &mut self.k2);
        combine(&mut self.y, x, h, [(A31, k1), (A32, &self.k2)]);
        f.eval(t + C3 * h, &self.y, &mut self.k3);
        combine(&mut self.y, x, h, [(A41, k1), (A42, &self.k2), (A43, &self.k3)]);
        f.eval(t + C4 * h, &self.y, &mut self.k4);
        combine(&mut self.y, x, h, [(A51, k1), (A52, &self.k2), (A53, &self.k3), (A54, &self.k4)]);
        f.eval(t + C5 * h, &self.y, &mut self.k5);
        combine(&mut self.y, x, h, [(A61, k1), (A62, &self.k2), (A63, &self.k3), (A64, &self.k4), (A65, &self.k5)]);
        f.eval(t + h, &self.y, &mut self.k6);
        combine(x_new, x, h, [(A71, k1), (A73, &self.k3), (A74, &self.k4), (A75, &self.k5), (A76, &self.k6)]);
        f.eval(t + h, x_new, &mut self.k7);

        // err_i = h Σ e_j k_j
        let (k3, k4, k5, k6, k7) = (&self.k3, &self.k4, &self.k5, &self.k6, &self.k7);
        rms_error(tol, x, x_new, |i| h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]))
    }

    fn finish<M: Model<N = N>>(&mut self, _f: &mut Field<'_, M>, _t_new: f64, _x_new: &State<N>, f_new: &mut State<N>) {
        // First same as last: k7 already is f(t + h, x_new).
        f_new.copy_from(&self.k7);
    }

    fn dense<M: Model<N = N>>(
        &mut self,
        _f: &mut Field<'_, M>,
        from: Step<'_, N>,
        (x_new, f_new): (&State<N>, &State<N>),
        out: &mut DenseStep<N>,
    ) {
        let Step { h, f0, .. } = from;
        hermite_dense(out, 5, from, x_new, f_new);
        weighted_sum(
            &mut out.r[4],
            h,
            [(D1, f0), (D3, &self.k3), (D4, &self.k4), (D5, &self.k5), (D6, &self.k6), (D7, f_new)],
        );
    }
}
