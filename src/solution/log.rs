//! The event log: one record per located event, exported as CSV. Read it
//! from [`Solution::events`](crate::Solution) or by guard handle with
//! [`Solution::events_of`](crate::Solution::events_of); the example on
//! [`Solution`](crate::Solution) shows both.

use crate::model::GuardId;

/// What happened at an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "csv", derive(serde::Serialize), serde(rename_all = "snake_case"))]
#[non_exhaustive]
pub enum EventKind {
    /// Transversal crossing of a switching surface: the mode flipped.
    Cross,
    /// The motion entered sliding on a switching surface (Filippov
    /// sliding: a relay, a sliding-mode controller, a friction law without
    /// a static bound, `Fs = Fc`, declared as a plain switching surface).
    SlideBegin,
    /// The motion left the sliding surface (multiplier at its bound).
    SlideEnd,
    /// The motion stuck on a set-valued surface
    /// ([`Guard::set_valued`](crate::Guard::set_valued): static friction):
    /// what [`EventKind::SlideBegin`] is on a switching surface.
    StickBegin,
    /// The motion slipped off a set-valued surface (the multiplier reached
    /// the static bound): what [`EventKind::SlideEnd`] is on a switching
    /// surface.
    StickEnd,
    /// A kink of a continuous field: integration restarted.
    Kink,
    /// A terminal event: the run stopped.
    Terminal,
    /// An observer event (logged only).
    Observer,
    /// A touch of a switching surface without crossing (grazing): mode kept.
    Graze,
    /// A reset guard's jump ([`Guard::reset`](crate::Guard::reset)): the
    /// model's reset map applied; the record holds the state before
    /// ([`Event::x`]) and after ([`Event::x_after`]).
    Reset,
    /// An accumulation of impacts (Zeno) summed: the run jumped to its
    /// time, onto the closed contact; states before and after as for
    /// [`EventKind::Reset`].
    Zeno,
    /// A unilateral contact closed (at rest on its surface: at t0, after
    /// an impact that left no normal velocity).
    ContactBegin,
    /// A closed contact opened: its force changed sign.
    LiftOff,
    /// The caller changed the state or the memory
    /// ([`Run::modify`](crate::Run::modify)); states before and after.
    Action,
}

impl EventKind {
    /// The name used in CSV files (`cross`, `slide_begin`, `stick_begin`, ...).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Cross => "cross",
            EventKind::SlideBegin => "slide_begin",
            EventKind::SlideEnd => "slide_end",
            EventKind::StickBegin => "stick_begin",
            EventKind::StickEnd => "stick_end",
            EventKind::Kink => "kink",
            EventKind::Terminal => "terminal",
            EventKind::Observer => "observer",
            EventKind::Graze => "graze",
            EventKind::Reset => "reset",
            EventKind::Zeno => "zeno",
            EventKind::ContactBegin => "contact_begin",
            EventKind::LiftOff => "lift_off",
            EventKind::Action => "action",
        }
    }

    /// Does the motion enter its surface here: sliding on a switching
    /// surface or sticking on a set-valued one ([`EventKind::SlideBegin`]
    /// or [`EventKind::StickBegin`])? For code that means either.
    ///
    /// ```
    /// use filippov::EventKind;
    /// assert!(EventKind::StickBegin.begins_sliding() && EventKind::SlideBegin.begins_sliding());
    /// assert!(!EventKind::Cross.begins_sliding() && !EventKind::StickEnd.begins_sliding());
    /// ```
    #[must_use]
    pub fn begins_sliding(self) -> bool {
        matches!(self, EventKind::SlideBegin | EventKind::StickBegin)
    }

    /// Does the motion leave its surface here ([`EventKind::SlideEnd`] or
    /// [`EventKind::StickEnd`])?
    ///
    /// ```
    /// use filippov::EventKind;
    /// assert!(EventKind::StickEnd.ends_sliding() && EventKind::SlideEnd.ends_sliding());
    /// assert!(!EventKind::StickBegin.ends_sliding());
    /// ```
    #[must_use]
    pub fn ends_sliding(self) -> bool {
        matches!(self, EventKind::SlideEnd | EventKind::StickEnd)
    }

    /// The kind logged for an event of a guard: entering or leaving a
    /// set-valued surface is sticking or slipping, on a switching surface
    /// sliding (the engine classifies both as sliding).
    pub(crate) fn on_surface(self, set_valued: bool) -> EventKind {
        match self {
            EventKind::SlideBegin if set_valued => EventKind::StickBegin,
            EventKind::SlideEnd if set_valued => EventKind::StickEnd,
            k => k,
        }
    }
}

/// The side of one guard: `+`, `-` or sliding (`s`), as in
/// [`Mode::label`](crate::Mode::label).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "csv", derive(serde::Serialize))]
#[non_exhaustive]
pub enum Side {
    /// `h > 0` (or `sgn = +1`).
    Plus,
    /// `h < 0`.
    Minus,
    /// Sliding (sticking) on the surface.
    Sliding,
    /// A unilateral contact closed ([`Mode::in_contact`](crate::Mode::in_contact)).
    Contact,
}

impl Side {
    /// The label character: `+`, `-` or `s`.
    #[must_use]
    pub fn as_char(self) -> char {
        match self {
            Side::Plus => '+',
            Side::Minus => '-',
            Side::Sliding => 's',
            Side::Contact => 'c',
        }
    }

    /// The side of guard `i` in a mode.
    pub(crate) fn of(mode: &crate::Mode, i: usize) -> Side {
        if mode.is_sliding_at(i) {
            Side::Sliding
        } else if mode.in_contact_at(i) {
            Side::Contact
        } else if mode.raw_side(i) < 0.0 {
            Side::Minus
        } else {
            Side::Plus
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.as_char())
    }
}

/// One located event: what changed, and the state only when asked for.
///
/// A record: read its public fields (only the run builds one, so a new
/// field is not a breaking change).
///
/// A record is a few dozen bytes whatever the model's size: the guards
/// involved at one instant each get a record (same `t`) with their own side
/// before and after. The state at the event costs `8·n` bytes and is kept
/// according to [`Options::event_states`](crate::Options::event_states)
/// (by default for models with at most
/// [`AUTO_EVENT_STATE_MAX`](crate::options::AUTO_EVENT_STATE_MAX)
/// components).
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Event {
    /// Event time.
    pub t: f64,
    /// The guard: the handle the model holds (compare with `==`); its
    /// [`index`](crate::GuardId::index) is the `guard` column of the CSV,
    /// its name [`Solution::guard_name`](crate::Solution::guard_name).
    pub guard: GuardId,
    /// What happened.
    pub kind: EventKind,
    /// The guard's side just before the event. A motion that starts on a
    /// sliding surface comes from neither side: its `slide_begin` (or
    /// `stick_begin`) at `t0` is logged from the slipping side `Plus` into
    /// `Sliding` (neither ever has `Sliding` before it).
    pub side_before: Side,
    /// The guard's side just after.
    pub side_after: Side,
    /// State at the event (after projection onto a sliding surface; for
    /// a jump, the state before it); empty when the run does not keep
    /// event states.
    pub x: Vec<f64>,
    /// The state after a jump, read with [`Event::x_after`] (boxed, one
    /// pointer: a record stays a few dozen bytes; a box of a slice would be
    /// two).
    #[allow(clippy::box_collection)]
    pub(crate) after: Option<Box<Vec<f64>>>,
}

impl Event {
    /// The record of guard `guard` at `t` from the modes before and after
    /// the event and the state, which is kept if `opts` asks for it.
    pub(crate) fn record(
        t: f64,
        guard: usize,
        kind: EventKind,
        (before, after): (&crate::Mode, &crate::Mode),
        x: &[f64],
        opts: &crate::Options,
    ) -> Event {
        let x = if opts.keeps_event_states(x.len()) { x.to_vec() } else { Vec::new() };
        let (side_before, side_after) = (Side::of(before, guard), Side::of(after, guard));
        // the one place where a kind gets its name: stick / slip on a
        // set-valued surface, slide on a switching one
        let kind = kind.on_surface(after.is_set_valued_at(guard));
        Event { t, guard: after.id(guard), kind, side_before, side_after, x, after: None }
    }

    /// The state after a jump ([`EventKind::Reset`], [`EventKind::Zeno`],
    /// [`EventKind::Action`]) when event states are kept; empty otherwise
    /// (an event that does not jump has one state, [`Event::x`]).
    #[must_use]
    pub fn x_after(&self) -> &[f64] {
        self.after.as_deref().map_or(&[], Vec::as_slice)
    }
}

impl Event {
    /// The record of the caller's change at `t` (no guard: its handle is
    /// of no declaration, its sides `+`), with the states before and after
    /// if `keep`.
    pub(crate) fn action(t: f64, x: &[f64], x_after: &[f64], keep: bool) -> Event {
        Event {
            t,
            guard: GuardId::new(0, 0),
            kind: EventKind::Action,
            side_before: Side::Plus,
            side_after: Side::Plus,
            x: if keep { x.to_vec() } else { Vec::new() },
            after: keep.then(|| Box::new(x_after.to_vec())),
        }
    }
}

/// Write an event log as CSV: `t,guard,kind,name,side_before,side_after`,
/// then the state names when the events hold states.
#[cfg(feature = "csv")]
pub(crate) fn write_events_csv<W: std::io::Write>(
    w: W,
    events: &[Event],
    guard_names: &[String],
    state_names: &[String],
    with_state: bool,
) -> std::io::Result<()> {
    /// One CSV record: the event's fields, then its state (if kept).
    #[derive(serde::Serialize)]
    struct Row<'a>(f64, Option<usize>, &'a str, &'a str, char, char, &'a [f64], &'a [f64]);
    let mut wtr = csv::WriterBuilder::new().has_headers(false).from_writer(w);
    let mut header: Vec<String> =
        ["t", "guard", "kind", "name", "side_before", "side_after"].iter().map(|s| (*s).to_string()).collect();
    // a log with jumps has the state after each event too (`<name>_after`;
    // the state itself for an event that does not jump)
    let jumps = with_state && events.iter().any(|e| !e.x_after().is_empty());
    if with_state {
        header.extend(state_names.iter().cloned());
    }
    if jumps {
        header.extend(state_names.iter().map(|n| format!("{n}_after")));
    }
    wtr.write_record(&header)?;
    for e in events {
        // an action of the caller names no guard
        let i = (e.kind != EventKind::Action).then(|| e.guard.index());
        let name = i.and_then(|i| guard_names.get(i)).map_or("", String::as_str);
        let x_after: &[f64] = if !jumps {
            &[]
        } else if e.x_after().is_empty() {
            &e.x
        } else {
            e.x_after()
        };
        let (before, after) = (e.side_before.as_char(), e.side_after.as_char());
        wtr.serialize(Row(e.t, i, e.kind.name(), name, before, after, &e.x, x_after))?;
    }
    wtr.flush()?;
    Ok(())
}
