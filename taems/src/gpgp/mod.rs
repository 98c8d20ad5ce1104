//! GPGP coordination: one [`Agent`] per vehicle, a sans-IO state machine.

mod agent;
mod evaluator;
mod message;
mod transport;

pub use agent::{Agent, AgentConfig, AgentError, Event, Failure};
pub use evaluator::{Evaluator, FileEvaluator};
pub use message::{CommitmentKind, Envelope, Finished, Message, Stage, Transmit};
pub use transport::TrafficStats;
// Messages carry these, but they are the scheduler's input and output: defined there
// so that dtc and schedule never import gpgp.
pub use crate::dtc::Estimate;
pub use crate::schedule::ScheduleEntry;
