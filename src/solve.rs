//! The driver for smooth runs: steps the integrator from `t0` to `t_end`
//! and records output (every step, or a grid through dense output).

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::Error;
use crate::integrator::Integrator;
use crate::method::{Dop853, Dopri5, Method, Rk4, Scheme};
use crate::model::{Mode, Model, State};
use crate::options::Options;
use crate::solution::{Incomplete, Solution};

/// Result of a run: the solution, or the error with the partial solution.
pub type SolveResult<N> = Result<Solution<N>, Box<Incomplete<N>>>;

/// Integrate `model` over `t_span = (t0, t_end)` from `x0`.
///
/// ```
/// use filippov::{solve, Method, Options, problems::Oscillator};
/// use nalgebra::SVector;
///
/// let model = Oscillator { omega: 2.0 };
/// let opts = Options::default().rtol(1e-10).atol(1e-12).uniform_grid(0.0, 1.0, 0.25);
/// let sol = solve(&model, Method::Dop853, (0.0, 1.0), SVector::from([1.0, 0.0]), &opts).unwrap();
/// assert_eq!(sol.t, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
/// assert!((sol.x[4][0] - 2.0f64.cos()).abs() < 1e-9);
/// ```
pub fn solve<M: Model>(
    model: M,
    method: Method,
    t_span: (f64, f64),
    x0: State<M::N>,
    opts: &Options,
) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    match method {
        Method::Rk4 => run::<M, Rk4<M::N>>(model, t_span, x0, opts),
        Method::Dopri5 => run::<M, Dopri5<M::N>>(model, t_span, x0, opts),
        Method::Dop853 => run::<M, Dop853<M::N>>(model, t_span, x0, opts),
    }
}

/// Check the span and the grid before anything runs.
pub(crate) fn check_span(t_span: (f64, f64), grid: Option<&[f64]>) -> Result<(), Error> {
    let (t0, t_end) = t_span;
    if !t0.is_finite() {
        return Err(Error::NonFiniteTime { what: "t0", value: t0 });
    }
    if !t_end.is_finite() {
        return Err(Error::NonFiniteTime { what: "t_end", value: t_end });
    }
    if t_end <= t0 {
        return Err(Error::EmptyOrReversedSpan { t0, t_end });
    }
    if let Some(g) = grid {
        for (index, &t) in g.iter().enumerate() {
            let reason = if !t.is_finite() {
                Some("not finite")
            } else if t < t0 || t > t_end {
                Some("outside the time span")
            } else if index > 0 && t < g[index - 1] {
                Some("not sorted")
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(Error::InvalidGrid { index, t, reason });
            }
        }
    }
    Ok(())
}

fn run<M: Model, S: Scheme<M::N>>(model: M, t_span: (f64, f64), x0: State<M::N>, opts: &Options) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    let names = model.state_names();
    let mut sol = Solution::new(names, S::METHOD, opts.dense_output);
    let fail = |error: Error, solution: Solution<M::N>| Err(Box::new(Incomplete { error, solution }));
    let n = model.dim().value();
    if sol.names.len() != n {
        let got = sol.names.len();
        return fail(Error::DimensionMismatch { what: "state names", expected: n, got }, sol);
    }
    let grid = opts.grid.as_deref();
    if let Err(e) = check_span(t_span, grid) {
        return fail(e, sol);
    }
    let (t0, t_end) = t_span;
    let mut integ = match Integrator::<M, S>::new(model, Mode::smooth(), t0, x0, opts) {
        Ok(i) => i,
        Err(e) => return fail(e, sol),
    };

    let mut next = 0; // next grid index to fill
    match grid {
        Some(g) => {
            while next < g.len() && g[next] <= t0 {
                sol.push(t0, integ.x().clone());
                next += 1;
            }
        }
        None => sol.push(t0, integ.x().clone()),
    }

    while integ.t() < t_end {
        if let Err(e) = integ.step(t_end) {
            sol.stats = integ.stats();
            return fail(e, sol);
        }
        let t = integ.t();
        let grid_due = grid.is_some_and(|g| next < g.len() && g[next] <= t);
        if grid_due || sol.wants_dense() {
            let x_end = integ.x().clone();
            let dense = integ.dense();
            if let Some(g) = grid {
                while next < g.len() && g[next] <= t {
                    let tg = g[next];
                    // The step end is known exactly; everything else comes
                    // from the interpolant.
                    let xg = if tg == t { x_end.clone() } else { dense.eval(tg) };
                    sol.push(tg, xg);
                    next += 1;
                }
            }
            sol.push_dense(dense);
        }
        if grid.is_none() {
            sol.push(t, integ.x().clone());
        }
    }
    sol.stats = integ.stats();
    Ok(sol)
}
