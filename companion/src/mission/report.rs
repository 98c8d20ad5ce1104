//! What one vehicle's run of the mission tells the world: progress lines as it goes (JSON
//! lines for `companion demo`, or logs) and its report at the end.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use taems::gpgp::ScheduleEntry;

use super::monitor::Fault;
use super::plots::{Phase, Track};

/// What one vehicle's run produced (the demo joins them).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MissionReport {
    pub vehicle: String,
    pub alternative: BTreeMap<String, String>,
    pub initial: Vec<ScheduleEntry>,
    #[serde(rename = "final")]
    pub final_: Vec<ScheduleEntry>,
    /// Sum of this vehicle's planned method costs in the first plan.
    pub planned_cost: f64,
    /// This vehicle's planned path (reference points, ENU).
    pub planned_path: Vec<[f64; 3]>,
    pub track: Track,
    pub phases: Vec<Phase>,
    /// Energy the vehicle reported at the end.
    pub measured_energy: Option<f64>,
    pub valve_deg: Option<f64>,
    pub completed: bool,
    pub error: Option<String>,
    /// What went wrong with this vehicle, as it was detected.
    #[serde(default)]
    pub faults: Vec<FaultRecord>,
    /// Every replan this vehicle's agent took part in.
    #[serde(default)]
    pub replans: Vec<ReplanRecord>,
}

/// A fault, when it was detected (vehicle time).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub vehicle: String,
    pub time_s: f64,
    pub fault: Fault,
    pub what: String,
}

/// One replan: why, from which plan to which, and how long the team took to agree.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplanRecord {
    pub epoch: u32,
    /// Vehicle time the replan began.
    pub time_s: f64,
    pub reason: String,
    pub excluded: Vec<String>,
    /// The alternative before (task → chosen child).
    pub from: BTreeMap<String, String>,
    /// The alternative agreed, once agreed.
    pub to: Option<BTreeMap<String, String>>,
    /// Planned energy of what is left of this vehicle's part, once agreed.
    pub planned_cost_left: Option<f64>,
    /// Vehicle seconds from the start of the replan to the agreed schedule.
    pub agreed_after_s: Option<f64>,
}

/// One progress line.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
pub struct ProgressLine {
    pub vehicle: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub primitive: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub percent: Option<f64>,
    /// A fault, as detected.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<FaultRecord>,
    /// A replan, when it began and again when it was agreed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replan: Option<ReplanRecord>,
}

impl ProgressLine {
    pub fn stage(vehicle: &str, stage: impl Into<String>) -> ProgressLine {
        ProgressLine { vehicle: vehicle.to_string(), stage: Some(stage.into()), ..ProgressLine::default() }
    }

    pub fn method(vehicle: &str, method: &str, primitive: &str, percent: f64) -> ProgressLine {
        ProgressLine { vehicle: vehicle.to_string(), method: Some(method.to_string()), primitive: Some(primitive.to_string()), percent: Some(percent), ..ProgressLine::default() }
    }
}

/// Prints `line` as a JSON line (for `companion demo`) or logs it.
pub fn emit(json: bool, line: &ProgressLine) {
    if json {
        if let Ok(s) = serde_json::to_string(line) {
            println!("{s}");
        }
    } else if let Some(f) = &line.fault {
        tracing::warn!(time_s = f.time_s, "fault: {}", f.what);
    } else if let Some(r) = &line.replan {
        match &r.to {
            None => tracing::warn!(epoch = r.epoch, reason = %r.reason, excluded = ?r.excluded, "replanning"),
            Some(to) => tracing::info!(epoch = r.epoch, alternative = ?to, planned_cost_left = ?r.planned_cost_left, agreed_after_s = ?r.agreed_after_s, "new plan agreed"),
        }
    } else {
        tracing::info!(stage = ?line.stage, method = ?line.method, primitive = ?line.primitive, percent = ?line.percent, "mission progress");
    }
}
