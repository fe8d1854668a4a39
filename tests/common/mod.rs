//! Helpers shared by the integration tests.
#![allow(dead_code)]

/// Observed orders `log(e_i / e_{i+1}) / log(h_i / h_{i+1})` of a sweep.
pub fn observed_orders(h: &[f64], err: &[f64]) -> Vec<f64> {
    h.windows(2).zip(err.windows(2)).map(|(h, e)| (e[0] / e[1]).ln() / (h[0] / h[1]).ln()).collect()
}

/// Least-squares slope of `ln y` against `ln x`.
pub fn log_log_slope(x: &[f64], y: &[f64]) -> f64 {
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let n = lx.len() as f64;
    let mx = lx.iter().sum::<f64>() / n;
    let my = ly.iter().sum::<f64>() / n;
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

use filippov::{Guard, GuardId, Guards, Incomplete, Mode, Model, SolveError, SolveResult};
use nalgebra::{Const, SVector};

/// Right-hand side of a closure model.
pub type Rhs<const D: usize> = Box<dyn Fn(f64, &SVector<f64, D>, &Mode, &mut SVector<f64, D>) + Send + Sync>;
/// Guard function of a closure model: `(i, t, x, mode) -> h_i`, by index
/// (the low-level path: the closures read the mode with `sgn_at(i)`).
pub type GuardFn<const D: usize> = Box<dyn Fn(usize, f64, &SVector<f64, D>, &Mode) -> f64 + Send + Sync>;

/// A model written as closures, so that a reproduction is a few lines:
/// `Closure::new(|t, x, m, dx| ..).guards(vec![..], |i, t, x, m| ..)`.
pub struct Closure<const D: usize> {
    pub rhs: Rhs<D>,
    pub guards: Vec<Guard>,
    pub guard: GuardFn<D>,
}

impl<const D: usize> Closure<D> {
    pub fn new(rhs: impl Fn(f64, &SVector<f64, D>, &Mode, &mut SVector<f64, D>) + Send + Sync + 'static) -> Self {
        Closure { rhs: Box::new(rhs), guards: Vec::new(), guard: Box::new(|_, _, _, _| f64::NAN) }
    }

    pub fn with_guards(
        mut self,
        guards: Vec<Guard>,
        guard: impl Fn(usize, f64, &SVector<f64, D>, &Mode) -> f64 + Send + Sync + 'static,
    ) -> Self {
        self.guards = guards;
        self.guard = Box::new(guard);
        self
    }
}

impl<const D: usize> Model for Closure<D> {
    type N = Const<D>;
    fn dim(&self) -> Const<D> {
        Const
    }
    fn rhs(&self, t: f64, x: &SVector<f64, D>, mode: &Mode, dx: &mut SVector<f64, D>) {
        (self.rhs)(t, x, mode, dx)
    }
    fn guards(&self) -> Guards {
        // a declaration per run, in index order (the closures use indices)
        self.guards.iter().cloned().collect()
    }
    fn guard(&self, id: GuardId, t: f64, x: &SVector<f64, D>, mode: &Mode) -> f64 {
        (self.guard)(id.index(), t, x, mode)
    }
}

/// The adaptive methods every guarantee is tested with.
pub const METHODS: [filippov::Method; 3] = [filippov::Method::Dopri5, filippov::Method::Dop853, filippov::Method::Ros4];

/// Distance in units in the last place between two finite doubles of the same sign.
pub fn ulps(a: f64, b: f64) -> u64 {
    let (ia, ib) = (a.to_bits() as i64, b.to_bits() as i64);
    (ia - ib).unsigned_abs()
}

/// `per_method! { name, ... }`: for each `fn name(method: Method)`, a module
/// `name` with one test per adaptive method (`dopri5`, `dop853`, `ros4`),
/// so a report shows which method fails.
#[macro_export]
macro_rules! per_method {
    ($($name:ident),* $(,)?) => {
        $(
            mod $name {
                #[test]
                fn dopri5() { super::$name(filippov::Method::Dopri5) }
                #[test]
                fn dop853() { super::$name(filippov::Method::Dop853) }
                #[test]
                fn ros4() { super::$name(filippov::Method::Ros4) }
            }
        )*
    };
}

/// The run error of a run that must stop mid-run (a setup error or a
/// finished run fails the test, naming what came back instead).
pub fn run_error<N: nalgebra::Dim>(r: SolveResult<N>) -> Box<Incomplete<N>>
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    match r {
        Err(SolveError::Run(inc)) => inc,
        Err(SolveError::Setup(e)) => panic!("a run error expected, got the setup error {e}"),
        Ok(sol) => panic!("a run error expected, the run finished ({} points)", sol.len()),
    }
}
