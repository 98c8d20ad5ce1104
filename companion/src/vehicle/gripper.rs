//! The gripper (MAV_CMD_DO_GRIPPER): grabs the UGV when perched, or the valve.

use mavlink::dialects::ardupilotmega::MavCmd;

use super::handle::Vehicle;
use super::command::Command;
use super::error::VehicleError;

const GRIPPER_INSTANCE: f32 = 1.0;
const RELEASE: f32 = 0.0;
const GRAB: f32 = 1.0;

pub struct Gripper<'a> {
    vehicle: &'a Vehicle,
}

impl Vehicle {
    pub fn gripper(&self) -> Gripper<'_> {
        Gripper { vehicle: self }
    }
}

impl<'a> Gripper<'a> {
    pub async fn grab(&self) -> Result<(), VehicleError> {
        self.vehicle
            .command_accepted("gripper grab", Command::long(MavCmd::MAV_CMD_DO_GRIPPER, [GRIPPER_INSTANCE, GRAB, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .await
    }

    pub async fn release(&self) -> Result<(), VehicleError> {
        self.vehicle
            .command_accepted("gripper release", Command::long(MavCmd::MAV_CMD_DO_GRIPPER, [GRIPPER_INSTANCE, RELEASE, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .await
    }
}
