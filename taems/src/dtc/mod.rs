//! Design-to-Criteria scheduling: alternatives bottom up, rated by client criteria; the
//! exact best (or k best) by branch and bound. Timed schedules are in
//! [`crate::schedule`].

mod alternative;
mod bound;
mod criteria;
mod dual;
mod evaluate;
mod fixing;
mod problem;
mod search;
mod stats;

pub use alternative::{choice_labels, methods_of_choices, Alternative};
pub use criteria::{Criteria, Meta, Ranges, Sliders, Thresholds};
pub use evaluate::evaluate_methods;
pub use search::{all_alternatives, best_alternative, best_alternatives, DtcError};
pub use stats::{Estimate, MethodStats, Stats};
