//! The coordination dialect generated at build time from `mavlink/coordination.xml`
//! (common.xml plus the COORD_* messages), so one link carries HEARTBEAT and coordination.

mod generated {
    include!(concat!(env!("OUT_DIR"), "/mod.rs"));
}

pub use generated::coordination::*;
