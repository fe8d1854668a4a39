//! Why a run ended: the record a finished [`Solution`](crate::Solution)
//! keeps, so that a run stopped by a condition is told apart from one that
//! reached its end time.

use crate::model::GuardId;
use crate::solution::analysis::Period;

/// How and when a run ended (without an error: an error is a
/// [`RunError`](crate::RunError)). [`Solution::ending`](crate::Solution::ending).
#[derive(Debug, Clone, PartialEq)]
pub struct Ending {
    /// The time the run ended at (its last output point when it has no
    /// output grid).
    pub t: f64,
    /// What ended it.
    pub reason: StopReason,
}

/// What ended a run.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum StopReason {
    /// It reached its stop time (the end of its span, or the time
    /// [`Run::set_stop_time`](crate::Run::set_stop_time) set).
    StopTime,
    /// A [`GuardKind::Terminal`](crate::GuardKind::Terminal) guard reached
    /// its zero.
    Terminal {
        /// The terminal guard.
        guard: GuardId,
    },
    /// The `count`-th crossing of the section of stop condition
    /// `condition` (the conditions numbered in the order they were added).
    Crossings {
        /// Which stop condition (0 for the first added).
        condition: usize,
        /// Crossings counted.
        count: usize,
    },
    /// The section of stop condition `condition` returned periodically for
    /// the number of periods asked.
    Periodic {
        /// Which stop condition.
        condition: usize,
        /// The detected period (of the last compared cycle).
        period: Period,
    },
    /// The `count`-th event the filter of stop condition `condition` kept.
    Events {
        /// Which stop condition.
        condition: usize,
        /// Events counted.
        count: usize,
    },
    /// The predicate of stop condition `condition` held at the end of a
    /// step.
    Predicate {
        /// Which stop condition.
        condition: usize,
    },
    /// An observer returned [`Control::Stop`](crate::Control::Stop).
    Observer,
}
