//! The entry point: checks, then the event engine (which for a model
//! without guards is a plain step loop).

use nalgebra::{DefaultAllocator, Dim, allocator::Allocator};

use crate::error::Error;
use crate::events::run;
use crate::integration::method::{Dop853, Dopri5, Method, Rk4, Ros4};
use crate::model::{Model, State};
use crate::options::Options;
use crate::solution::{Incomplete, MAX_STORED_VALUES, Solution, SolveResult};

/// Integrate `model` over `t_span = (t0, t_end)` from `x0`.
///
/// ```
/// use filippov::{solve, Method, Options};
/// use filippov_problems::Oscillator;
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
    DefaultAllocator: Allocator<M::N> + Allocator<M::N, M::N>,
{
    if let Err(error) = check_storage(model.dim().value(), opts) {
        let solution = Solution::new(model.state_names(), method, opts.dense_output);
        return Err(Box::new(Incomplete { error, solution }));
    }
    let result = match method {
        Method::Rk4 => run::<M, Rk4<M::N>>(model, t_span, x0, opts),
        Method::Dopri5 => run::<M, Dopri5<M::N>>(model, t_span, x0, opts),
        Method::Dop853 => run::<M, Dop853<M::N>>(model, t_span, x0, opts),
        Method::Ros4 => run::<M, Ros4<M::N>>(model, t_span, x0, opts),
    };
    // a storage overflow cut the output short: that is the first cause
    match result {
        Ok(solution) => match solution.overflow_error() {
            Some(error) => Err(Box::new(Incomplete { error, solution })),
            None => Ok(solution),
        },
        Err(mut inc) => {
            if let Some(error) = inc.solution.overflow_error() {
                inc.error = error;
            }
            Err(inc)
        }
    }
}

/// Before anything runs: a kept invalid grid request, and a grid whose
/// states would not fit in [`MAX_STORED_VALUES`].
fn check_storage(n: usize, opts: &Options) -> Result<(), Error> {
    if let Some(e) = &opts.grid_error {
        return Err(e.clone());
    }
    if let Some(g) = &opts.grid {
        let values = g.len() as f64 * (n as f64 + 1.0);
        if values > MAX_STORED_VALUES as f64 {
            return Err(Error::InvalidGrid {
                index: 0,
                t: g.first().copied().unwrap_or(f64::NAN),
                reason: "whose states would exceed MAX_STORED_VALUES = 2^28 numbers",
                points: Some(g.len() as f64),
            });
        }
    }
    Ok(())
}
