//! A stick–slip study: two blocks on a moving belt (issue 16).
//!
//! `m1 x1'' = −k1 x1 − kc (x1 − x2) − c (x1' − vb) − F1`,
//! `m2 x2'' = −kc (x2 − x1) − c (x2' − vb) − F2`, Coulomb friction
//! `Fc = 0.5` with static `Fs = 1` on each block's velocity relative to the
//! belt; both blocks start stuck.
//!
//! ```text
//! cargo run --release -p filippov-examples --example stick_slip_2dof [-- OUT_DIR]
//! ```
//!
//! 1. one exact run, ended when its cycle has repeated: stick intervals,
//!    stuck fractions, the period and the events of one period;
//! 2. the belt speed swept over 40 values in parallel: one row per speed,
//!    and the Poincaré points of a bifurcation diagram (CSV);
//! 3. ideal against regularized friction, analysed by the same calls.

use filippov::elements::{Friction, FrictionSet, STICTION_PEAK};
use filippov::nalgebra::{Const, SVector};
use filippov::{ComparisonSpec, Direction, GuardId, Guards, Method, Mode, Model, Options, Run, Semantics};
use filippov::{StopReason, Stuck, Sweep, compare, fraction_of, linspace, solve, solve_stiff};

const M: [f64; 2] = [1.0, 0.5];
const K1: f64 = 1.0; // wall spring
const KC: f64 = 2.0; // coupling spring
const C: f64 = 0.1; // damping relative to the belt
const FC: f64 = 0.5; // kinetic friction
const FS: f64 = 1.0; // static friction

/// The two blocks; state `[x1, v1, x2, v2]`.
struct TwoBlocks {
    vb: f64,
    guards: Guards,
    contacts: FrictionSet,
}

impl TwoBlocks {
    fn new(vb: f64) -> Self {
        let (mut guards, mut contacts) = (Guards::new(), FrictionSet::new());
        for (v, name) in [(1, "slip1"), (3, "slip2")] {
            // each friction force acts on its own block only: independent
            contacts.add(&mut guards, name, Friction::builder(FC, FS, v).relative_to(vb).independent());
        }
        TwoBlocks { vb, guards, contacts }
    }
    fn slip(&self, k: usize) -> GuardId {
        self.contacts[k].id()
    }
}

impl Model for TwoBlocks {
    type N = Const<4>;
    fn dim(&self) -> Const<4> {
        Const
    }
    fn guards(&self) -> Guards {
        self.guards.clone()
    }
    fn guard(&self, id: GuardId, _t: f64, x: &SVector<f64, 4>, _mode: &Mode) -> f64 {
        self.contacts.guard_at(id, x).unwrap_or(f64::NAN)
    }
    fn rhs(&self, _t: f64, x: &SVector<f64, 4>, mode: &Mode, dx: &mut SVector<f64, 4>) {
        let spring = KC * (x[0] - x[2]);
        dx[0] = x[1];
        dx[1] = (-K1 * x[0] - spring - C * (x[1] - self.vb) - self.contacts.force(0, x, mode)) / M[0];
        dx[2] = x[3];
        dx[3] = (spring - C * (x[3] - self.vb) - self.contacts.force(1, x, mode)) / M[1];
    }
}

/// The Poincaré section: block 1 passing the belt speed from below.
fn section(vb: f64) -> impl Fn(f64, &SVector<f64, 4>) -> f64 {
    move |_, x| x[1] - 0.5 * vb
}

fn stuck(vb: f64) -> SVector<f64, 4> {
    SVector::from([0.0, vb, 0.0, vb])
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "target/stick_slip_2dof".into()));
    std::fs::create_dir_all(&out)?;
    let opts = Options::default().rtol(1e-10).atol(1e-12).dense_output(true);

    // ---- 1. one exact run, ended when the cycle has repeated three times ----
    let vb = 0.2;
    let model = TwoBlocks::new(vb);
    let mut run = Run::new(&model, Method::Dopri5, (0.0, 1e4), stuck(vb), &opts)?;
    run.stop_after_periods(section(vb), Direction::Rising, 3, 1e-6);
    let end = run.run_to_end()?;
    let sol = run.finish()?;
    let StopReason::Periodic { period, .. } = end.reason else { return Err(format!("{end:?}").into()) };
    println!(
        "vb = {vb}: periodic after t = {:.4}, period {:.6} ({} crossings)",
        end.t, period.period, period.crossings
    );
    let cycle = (period.start, period.end);
    for k in 0..2 {
        let sticks = sol.stick_intervals(model.slip(k));
        println!(
            "  block {}: stuck {:.4} of the cycle, {} sticks in all",
            k + 1,
            fraction_of(&sticks, cycle),
            sticks.len()
        );
    }
    let one_period: Vec<String> = sol
        .events
        .iter()
        .filter(|e| e.t >= cycle.0 && e.t < cycle.1)
        .map(|e| format!("{}@{:.3}", e.kind.name(), e.t))
        .collect();
    println!("  events of one period: {}", one_period.join(" "));
    sol.write_csv(out.join("exact.csv"))?;

    // ---- 2. the belt speed swept over 40 values, in parallel ----
    let speeds = linspace(0.05, 1.0, 40)?;
    let rows = Sweep::new().run(&speeds, |&vb| -> Result<(f64, [f64; 2], Vec<f64>), String> {
        let model = TwoBlocks::new(vb);
        let mut run = Run::new(&model, Method::Dopri5, (0.0, 3000.0), stuck(vb), &opts).map_err(|e| e.to_string())?;
        run.stop_after_periods(section(vb), Direction::Rising, 3, 1e-6);
        let end = run.run_to_end().map_err(|e| e.to_string())?;
        let sol = run.finish().map_err(|e| e.to_string())?;
        let (period, window) = match end.reason {
            StopReason::Periodic { period, .. } => (period.period, (period.start, period.end)),
            _ => (f64::NAN, (1500.0, 3000.0)), // not periodic by 3000 s: the last half
        };
        let fractions = [0, 1].map(|k| fraction_of(&sol.stick_intervals(model.slip(k)), window));
        let points = sol.section(section(vb), Direction::Rising).iter().rev().take(20).map(|c| c.x[0]).collect();
        Ok((period, fractions, points))
    });
    let (mut table, mut points) = (String::from("vb,period,stuck1,stuck2,failure\n"), String::from("vb,x1\n"));
    let mut periodic = 0;
    for (vb, row) in speeds.iter().zip(&rows) {
        match row {
            Ok(Ok((period, [s1, s2], xs))) => {
                periodic += usize::from(period.is_finite());
                table += &format!("{vb},{period},{s1},{s2},\n");
                xs.iter().for_each(|x| points += &format!("{vb},{x}\n"));
            }
            Ok(Err(e)) => table += &format!("{vb},,,,{e}\n"),
            Err(panic) => table += &format!("{vb},,,,{panic}\n"),
        }
    }
    std::fs::write(out.join("sweep.csv"), table)?;
    std::fs::write(out.join("bifurcation.csv"), points)?;
    println!("sweep: {} speeds, {periodic} periodic within 3000 s -> {}", speeds.len(), out.display());

    // ---- 3. ideal against regularized, by the same analysis ----
    let t_end = 600.0;
    let exact = solve(&model, Method::Dopri5, (0.0, t_end), stuck(vb), &opts)?;
    let grid: Vec<f64> = (0..=6000).map(|i| f64::from(i) * 0.1).collect();
    let rel = |k: usize| move |_: f64, x: &SVector<f64, 4>| x[2 * k + 1] - vb;
    let (rel0, rel1, s) = (rel(0), rel(1), section(vb));
    println!("  eps      stuck1 diff   stuck2 diff   period diff   RHS evals (exact {})", exact.stats.rhs_evals);
    for eps in [1e-2, 1e-3, 1e-4] {
        let reg =
            solve_stiff(&model, Method::Ros4, (0.0, t_end), stuck(vb), &opts.clone().semantics(Semantics::Tanh(eps)))?;
        let below = 2.0 * STICTION_PEAK * eps; // "stuck": |v − vb| below the creep of the regularized law
        let spec = ComparisonSpec::new(grid.clone(), (300.0, t_end))
            .contact(Stuck::Guard(model.slip(0)), Stuck::Below(&rel0, below))
            .contact(Stuck::Guard(model.slip(1)), Stuck::Below(&rel1, below))
            .period(&s, Direction::Rising, 1e-3);
        let c = compare(&exact, &reg, &spec);
        let d = &c.stuck_fraction_difference;
        let dp = c.period_difference.map_or("none".into(), |p| format!("{p:+.2e}"));
        println!("  {eps:.0e}   {:+.2e}     {:+.2e}     {dp:>9}     {}", d[0], d[1], reg.stats.rhs_evals);
    }
    Ok(())
}
