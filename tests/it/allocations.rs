//! Heap allocations on the step and event path (issue 18, target 2): a
//! counting global allocator, per thread (the test harness runs tests in
//! parallel; each test reads only its own thread's counter), and three
//! event-driven runs driven one step at a time through [`Run::step`]:
//!
//! - the free Coulomb oscillator of `benches/event_cost.rs` (100
//!   half-cycles, DOP853 at rtol 1e-10, 100 events),
//! - the stick–slip belt of the same bench (100 cycles, 201 events),
//! - a 100-block friction chain, mostly stuck (`examples/stuck_chain.rs`
//!   with `DV=0.01`: DP5 at rtol 1e-8, 5 s).
//!
//! **What a record may allocate, and how it is counted.** The solution is
//! the caller's: it grows with the run. Every step, the test reads the
//! capacities of the solution's vectors (`t`, `x`, `events`) and what was
//! appended, and allows exactly
//!
//! - one allocation for each of those vectors whose capacity changed (its
//!   amortized growth: `Vec` grows by one `alloc`/`realloc` call),
//! - one for each output point whose state lives on the heap (a `DVector`
//!   state; an `SVector` state is stored inline),
//! - one for each new event record that keeps its state (`Event::x`, by
//!   default for at most 64 components; the chain's 200 are not kept).
//!
//! Anything else a step allocates is the engine's, and the engine's count
//! must be **exactly 0** for every step (event or not) of the second half
//! of the run's events: N events and 2N events cost the engine the same
//! allocations. In the first half, work lists that size themselves on first
//! use (growing to the largest sliding set the run reaches) may allocate,
//! at most [`WARM_UP_ALLOCATIONS`] times in all ([`WARM_UP_ALLOCATIONS_CHAIN`]
//! for the chain's 100 surfaces). Set
//! `FILIPPOV_ALLOC_TRACE=1` to print a backtrace of every allocation made
//! in the second half (records included), for finding one.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::PI;

use filippov::{Advance, Method, Options, Run};
use filippov_problems::{CoulombOscillator, FrictionChain};
use nalgebra::{Dim, SVector};

/// The system allocator, counting every `alloc`, `alloc_zeroed` and
/// `realloc` call of the calling thread.
struct Counting;

thread_local! {
    static CALLS: Cell<u64> = const { Cell::new(0) };
    /// Print a backtrace per allocation while set (and not inside one).
    static TRACE: Cell<bool> = const { Cell::new(false) };
    static IN_TRACE: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    // (`try_with`: a thread being torn down still allocates)
    let _ = CALLS.try_with(|c| c.set(c.get() + 1));
    if TRACE.try_with(Cell::get).unwrap_or(false) && !IN_TRACE.try_with(Cell::get).unwrap_or(true) {
        IN_TRACE.with(|t| t.set(true));
        eprintln!("engine allocation:\n{}", std::backtrace::Backtrace::force_capture());
        IN_TRACE.with(|t| t.set(false));
    }
}

// SAFETY: every call is forwarded unchanged to `System`; the counter is a
// thread-local `Cell` with a const initializer (no allocation, no destructor).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded with the caller's layout
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: as above
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as above (the pointer came from this allocator, i.e. `System`)
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn calls() -> u64 {
    CALLS.with(Cell::get)
}

/// At most this many allocations of the engine during the first half of a
/// run's events with one guard: its work lists sized on first use (a few
/// dozen lists, each allocated once or twice), whatever the run's length.
const WARM_UP_ALLOCATIONS: u64 = 48;

/// The same with the 100 surfaces of the chain: lists of up to 2·100
/// values grow by doubling while the sliding set grows to 100 (about eight
/// doublings each, a few dozen lists).
const WARM_UP_ALLOCATIONS_CHAIN: u64 = 256;

/// What a run allocated, split by who.
#[derive(Debug, Default)]
struct Tally {
    events: usize,
    steps: usize,
    /// The records' own allocations (as the module doc counts them).
    records: u64,
    /// The engine's during the warm-up, and after it.
    warm_up: u64,
    engine: u64,
    /// The engine's allocations after the warm-up, on steps that ended at
    /// an event.
    on_events: u64,
}

/// Drive `run` to its end one step at a time and split every step's
/// allocations into the records' and the engine's. `heap_state`: the
/// state type lives on the heap (one allocation per output point).
/// `warm_up`: the events after which the engine may allocate no more.
fn tally<N: Dim>(mut run: Run<'_, N>, heap_state: bool, warm_up: usize) -> Tally
where
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<N>,
{
    let trace = std::env::var_os("FILIPPOV_ALLOC_TRACE").is_some();
    // (the events at t0, logged before the first step, included)
    let mut t = Tally { events: run.solution().events.len(), ..Tally::default() };
    loop {
        let s = run.solution();
        let caps = (s.t.capacity(), s.x.capacity(), s.events.capacity());
        let (points, logged) = (s.x.len(), s.events.len());
        let warm = t.events >= warm_up;
        TRACE.with(|c| c.set(trace && warm));
        let before = calls();
        let advance = run.step().expect("the run succeeds");
        let spent = calls() - before;
        TRACE.with(|c| c.set(false));
        let s = run.solution();
        let grown = u64::from(s.t.capacity() != caps.0)
            + u64::from(s.x.capacity() != caps.1)
            + u64::from(s.events.capacity() != caps.2);
        let states = if heap_state { (s.x.len() - points) as u64 } else { 0 };
        let kept = s.events[logged..].iter().filter(|e| !e.x.is_empty()).count() as u64;
        let records = grown + states + kept;
        assert!(spent >= records, "a step allocated {spent} times, less than its records' {records}");
        let engine = spent - records;
        t.records += records;
        t.steps += 1;
        t.events += s.events.len() - logged;
        if warm {
            t.engine += engine;
            if matches!(advance, Advance::Event { .. }) {
                t.on_events += engine;
            }
        } else {
            t.warm_up += engine;
        }
        if matches!(advance, Advance::Ended(_)) {
            return t;
        }
    }
}

fn check(name: &str, t: &Tally, events: usize, warm_up_allocations: u64) {
    eprintln!("{name}: {t:?}");
    assert_eq!(t.events, events, "{name}: the run's events");
    assert!(t.warm_up <= warm_up_allocations, "{name}: {} engine allocations in the first half", t.warm_up);
    assert_eq!(t.engine, 0, "{name}: engine allocations after the warm-up ({} on event steps)", t.on_events);
}

fn coulomb_opts() -> Options {
    Options::default().rtol(1e-10).atol(1e-12)
}

/// The free Coulomb oscillator of `benches/event_cost.rs`: 100 located
/// turning points, each a cross.
#[test]
fn coulomb_oscillator_events_allocate_nothing() {
    let osc = CoulombOscillator::new(1.0, 1.0, 0.0, 0.001, 0.001, 0.0);
    let span = (0.0, 100.5 * PI);
    let run = Run::new(osc, Method::Dop853, span, SVector::from([1.0, 0.0]), &coulomb_opts()).unwrap();
    check("coulomb", &tally(run, false, 50), 100, WARM_UP_ALLOCATIONS);
}

/// The stick–slip belt of `benches/event_cost.rs`: 100 cycles of stick
/// (the multiplier followed, its bound bracketed) and slip.
#[test]
fn belt_stick_slip_events_allocate_nothing() {
    let belt = CoulombOscillator::new(1.0, 1.0, 0.0, 0.5, 1.0, 0.2);
    let period = 2.0 * (PI - (0.5f64 / 0.2).atan()) + 2.0 * 0.5 / 0.2;
    let span = (0.0, 5.0 + 100.0 * period);
    let run = Run::new(belt, Method::Dop853, span, SVector::from([0.0, 0.2]), &coulomb_opts()).unwrap();
    check("belt", &tally(run, false, 100), 201, WARM_UP_ALLOCATIONS);
}

/// A 100-block friction chain, all blocks near the belt speed: they stick
/// at once, then break away one by one (`examples/stuck_chain.rs`,
/// `DV=0.01`); independent surfaces, DP5 at rtol 1e-8.
#[test]
fn friction_chain_events_allocate_nothing() {
    let n = 100;
    let chain = FrictionChain::new(n, 1.0, 1.0, 0.5, 0.5, 1.0, 0.2);
    let x0 = FrictionChain::spread_start(n, 0.2, 0.01);
    let opts = Options::default().rtol(1e-8).atol(1e-10);
    let run = Run::new(chain, Method::Dopri5, (0.0, 5.0), x0, &opts).unwrap();
    check("chain100", &tally(run, true, 81), 162, WARM_UP_ALLOCATIONS_CHAIN);
}

/// The accounting can fail: a model whose field allocates on every call is
/// caught (its allocations are the engine's, since the records explain
/// none of them).
#[test]
fn an_allocating_field_is_counted() {
    use filippov::{Guard, GuardId, Guards, Mode, Model};
    use nalgebra::Const;
    struct Leaky(Guards, GuardId);
    impl Model for Leaky {
        type N = Const<1>;
        fn dim(&self) -> Const<1> {
            Const
        }
        fn rhs(&self, t: f64, _x: &SVector<f64, 1>, mode: &Mode, dx: &mut SVector<f64, 1>) {
            let v = std::hint::black_box(vec![t; 3]);
            dx[0] = v[0].cos() - 0.5 * mode.sgn(self.1);
        }
        fn guards(&self) -> Guards {
            self.0.clone()
        }
        fn guard(&self, _id: GuardId, _t: f64, x: &SVector<f64, 1>, _mode: &Mode) -> f64 {
            x[0]
        }
    }
    let mut g = Guards::new();
    let id = g.add(Guard::switching("x").affine(vec![(0, 1.0)]));
    let run = Run::new(Leaky(g, id), Method::Dopri5, (0.0, 20.0), SVector::from([0.1]), &coulomb_opts()).unwrap();
    let t = tally(run, false, 1);
    assert!(t.events > 1, "{t:?}");
    assert!(t.engine > 0, "{t:?}");
}
