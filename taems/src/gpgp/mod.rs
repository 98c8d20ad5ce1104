//! GPGP coordination: one [`Agent`] per vehicle, a sans-IO state machine.

mod agent;
mod evaluator;
mod message;
mod transport;

pub use agent::{Agent, AgentConfig, AgentError, Event, Failure};
pub use evaluator::{Evaluator, FileEvaluator};
pub use message::{CommitmentKind, Envelope, Estimate, Message, ScheduleEntry, Stage, Transmit};
