//! Classical fourth-order Runge–Kutta, fixed step (the classic
//! textbook baseline). Dense output: cubic Hermite from the end-point derivatives,
//! third order between steps, free because `f(t + h, x_new)` is the next
//! step's first stage anyway.

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use super::{Field, Method, Scheme, Step, Tolerances, combine, work};
use crate::model::{Model, State};

/// Classical RK4 work space.
pub(crate) struct Rk4<N: Dim>
where
    DefaultAllocator: Allocator<N>,
{
    k2: State<N>,
    k3: State<N>,
    k4: State<N>,
    y: State<N>,
}

impl<N: Dim> Scheme<N> for Rk4<N>
where
    DefaultAllocator: Allocator<N>,
{
    const METHOD: Method = Method::Rk4;
    const ADAPTIVE: bool = false;
    const CONTROL_ORDER: f64 = 4.0;
    const CONTROLLER: (f64, f64, f64) = (0.2, 10.0, 0.0);

    fn new(n: N) -> Self {
        let [k2, k3, k4, y] = work(n);
        Rk4 { k2, k3, k4, y }
    }

    fn attempt<M: Model<N = N>>(
        &mut self,
        f: &mut Field<'_, M>,
        from: Step<'_, N>,
        _tol: &Tolerances,
        x_new: &mut State<N>,
    ) -> f64 {
        let Step { t, h, x, f0 } = from;
        combine(&mut self.y, x, 0.5 * h, [(1.0, f0)]);
        f.eval(t + 0.5 * h, &self.y, &mut self.k2);
        combine(&mut self.y, x, 0.5 * h, [(1.0, &self.k2)]);
        f.eval(t + 0.5 * h, &self.y, &mut self.k3);
        combine(&mut self.y, x, h, [(1.0, &self.k3)]);
        f.eval(t + h, &self.y, &mut self.k4);
        combine(x_new, x, h / 6.0, [(1.0, f0), (2.0, &self.k2), (2.0, &self.k3), (1.0, &self.k4)]);
        if x_new.iter().all(|v| v.is_finite()) { 0.0 } else { f64::NAN }
    }
}
