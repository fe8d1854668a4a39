//! The smooth fast path: a model without guards runs the plain step loop
//! on the model itself (no wrapper, no guard bookkeeping).

use nalgebra::{DefaultAllocator, allocator::Allocator};

use crate::events::record::{record_start, record_step};
use crate::events::{Problem, fail, misuse_error, start_failure};
use crate::integration::integrator::Integrator;
use crate::integration::method::Scheme;
use crate::model::{Mode, Model};
use crate::outcome::SolveResult;
use crate::solution::Solution;

/// A model without guards: the plain step loop on the model itself (no
/// wrapper, no guard bookkeeping), the fast path for smooth problems.
pub(super) fn run_smooth<M: Model, S: Scheme<M::N>>(p: Problem<'_, M>, mut sol: Solution<M::N>) -> SolveResult<M::N>
where
    DefaultAllocator: Allocator<M::N>,
{
    let Problem { model, t_span, x0, opts } = p;
    let (t0, t_end) = t_span;
    let grid = opts.grid.as_deref();
    // the mode of a declaration of no guards: any handle read is foreign
    // (a read costs nothing unless the model makes one, a misuse anyway)
    let mode = Mode::of_sets(std::sync::Arc::from(Vec::new()));
    let mut integ = match Integrator::<M, S>::new(model, mode, t0, x0, opts) {
        Ok(i) => i,
        Err(error) => return Err(start_failure(error, sol)),
    };
    let misuse = |integ: &Integrator<M, S>, t: f64| integ.mode().take_misuse().map(|m| misuse_error(m, t, 0));
    let mut next = record_start(&mut sol, grid, t0, integ.x());
    if let Some(e) = misuse(&integ, t0) {
        sol.stats = integ.stats();
        sol.set_reached(integ.t());
        return fail(e, sol);
    }
    while integ.t() < t_end {
        if let Err(error) = integ.step(t_end) {
            sol.stats = integ.stats();
            sol.set_reached(integ.t());
            return fail(error, sol);
        }
        let tb = integ.t();
        if let Some(e) = misuse(&integ, tb) {
            sol.stats = integ.stats();
            sol.set_reached(integ.t());
            return fail(e, sol);
        }
        record_step(&mut sol, &mut integ, grid, &mut next, tb);
    }
    sol.stats = integ.stats();
    sol.set_reached(integ.t());
    Ok(sol)
}
