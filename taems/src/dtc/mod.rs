//! Design-to-Criteria scheduling: alternatives bottom up, rated by client criteria; the
//! exact best (or k best) by branch and bound. Timed schedules are in
//! [`crate::schedule`].

mod criteria;
mod search;
mod stats;

pub use criteria::{Criteria, Meta, Ranges, Sliders, Thresholds};
pub use search::{
    all_alternatives, best_alternative, best_alternatives, choice_labels, evaluate_methods, methods_of_choices,
    Alternative, DtcError,
};
pub use stats::{MethodStats, Stats};
