//! The SITL: per vehicle an ArduPilot-like autopilot emulator over a physics model.
