//! Collision model: the yard's obstacles and the robots' bodies, with parry3d.

mod column;
mod convert;
mod robot;
mod world;

pub use robot::{Robot, RobotError, RobotKind, CARRY_DECK_BELOW_UAV_CENTRE};
pub use world::{World, CONTACT_TOLERANCE_M};
