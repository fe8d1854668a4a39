//! The event log: one record per located event, exported as CSV.

use std::io::Write;

use serde::Serialize;

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Transversal crossing of a switching surface: the mode flipped.
    Cross,
    /// The motion entered sliding (sticking) on a switching surface.
    SlideBegin,
    /// The motion left the sliding surface (multiplier at its bound).
    SlideEnd,
    /// A kink of a continuous field: integration restarted.
    Kink,
    /// A terminal event: the run stopped.
    Terminal,
    /// An observer event (logged only).
    Observer,
    /// A touch of a switching surface without crossing (grazing): mode kept.
    Graze,
}

impl EventKind {
    /// The name used in CSV files (`cross`, `slide_begin`, ...).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Cross => "cross",
            EventKind::SlideBegin => "slide_begin",
            EventKind::SlideEnd => "slide_end",
            EventKind::Kink => "kink",
            EventKind::Terminal => "terminal",
            EventKind::Observer => "observer",
            EventKind::Graze => "graze",
        }
    }
}

/// One located event.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Event time.
    pub t: f64,
    /// Index of the guard.
    pub guard: usize,
    /// What happened.
    pub kind: EventKind,
    /// Mode label before (one character per guard: `+`, `-`, `s`).
    pub mode_before: String,
    /// Mode label after.
    pub mode_after: String,
    /// State at the event (after projection onto a sliding surface).
    pub x: Vec<f64>,
}

/// Write an event log as CSV: `t,guard,kind,name,mode_before,mode_after,<state names>`.
pub(crate) fn write_events_csv<W: Write>(
    w: W,
    events: &[Event],
    guard_names: &[String],
    state_names: &[String],
) -> Result<(), crate::Error> {
    let mut wtr = csv::WriterBuilder::new().has_headers(false).from_writer(w);
    let mut header = vec!["t", "guard", "kind", "name", "mode_before", "mode_after"];
    header.extend(state_names.iter().map(String::as_str));
    wtr.write_record(&header)?;
    #[derive(Serialize)]
    struct Row<'a>(f64, usize, &'a str, &'a str, &'a str, &'a str, &'a [f64]);
    for e in events {
        let name = guard_names.get(e.guard).map(String::as_str).unwrap_or("");
        wtr.serialize(Row(e.t, e.guard, e.kind.name(), name, &e.mode_before, &e.mode_after, &e.x))?;
    }
    wtr.flush()?;
    Ok(())
}
