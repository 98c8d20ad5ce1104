//! The battery a monitor reports: it holds the vehicle's `battery_energy`
//! (scenario energy units) and gives what the energy model draws, times the
//! drain multiplier (SIM_BATT_DRAIN), as consumed charge: consumed mAh =
//! drawn / battery_energy × BATT_CAPACITY. A 3S LiPo's resting voltage follows
//! the charge left (12.6 V full, 9.9 V empty); the current follows the charge
//! drawn per second. The failsafe levels are ArduPilot's AP_BattMonitor ones:
//! BATT_CRT_VOLT / BATT_LOW_VOLT held for BATT_LOW_TIMER, BATT_CRT_MAH /
//! BATT_LOW_MAH of charge left, each level reached once.

use mavlink::dialects::ardupilotmega::MavBatteryChargeState;

const CELLS: f64 = 3.0;
/// One cell's resting voltage by state of charge (0 = empty, 1 = full), piecewise linear.
const CELL_CURVE: [(f64, f64); 6] = [(0.0, 3.30), (0.05, 3.45), (0.10, 3.55), (0.50, 3.75), (0.90, 4.05), (1.0, 4.20)];
/// Time constant of the current's filter, seconds.
const CURRENT_TAU_S: f64 = 0.5;

/// A battery failsafe level (ArduPilot's order: none < low < critical).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    None,
    Low,
    Critical,
}

impl Level {
    /// As STATUSTEXT says it ("Battery 1 is low ...").
    pub fn word(self) -> &'static str {
        match self {
            Level::None => "ok",
            Level::Low => "low",
            Level::Critical => "critical",
        }
    }
}

/// The thresholds of the failsafe levels (BATT_ parameters; 0 = off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub capacity_mah: f64,
    pub low_volt: f64,
    pub crt_volt: f64,
    pub low_mah: f64,
    pub crt_mah: f64,
    pub low_timer_s: f64,
}

/// What BATTERY_STATUS and SYS_STATUS carry, in their units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryReport {
    pub voltage_mv: u16,
    /// Centiamperes.
    pub current_ca: i16,
    pub remaining_pct: i8,
    pub consumed_mah: i32,
    /// What the battery has given, scenario energy units (BATTERY_STATUS.energy_consumed, hJ).
    pub drawn: f64,
    pub charge_state: MavBatteryChargeState,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Battery {
    /// Capacity, scenario energy units.
    capacity: f64,
    /// Drawn from the battery so far, scenario energy units.
    drawn: f64,
    last_energy: f64,
    last_us: Option<u64>,
    current_a: f64,
    /// The highest failsafe level reached.
    pub level: Level,
    low_volt_since_us: Option<u64>,
    crt_volt_since_us: Option<u64>,
}

impl Battery {
    /// A full battery of `capacity` scenario energy units.
    pub fn new(capacity: f64) -> Battery {
        Battery {
            capacity: capacity.max(f64::MIN_POSITIVE),
            drawn: 0.0,
            last_energy: 0.0,
            last_us: None,
            current_a: 0.0,
            level: Level::None,
            low_volt_since_us: None,
            crt_volt_since_us: None,
        }
    }

    /// Follows the vehicle's energy (drawn so far, scenario units) at `now_us`: the
    /// increase since the last call comes out of the battery `drain` times over.
    pub fn update(&mut self, now_us: u64, energy: f64, drain: f64, capacity_mah: f64) {
        let spent = (energy - self.last_energy).max(0.0) * drain.max(0.0);
        self.last_energy = energy;
        self.drawn += spent;
        if let Some(last) = self.last_us {
            let dt = now_us.saturating_sub(last) as f64 * 1e-6;
            if dt > 0.0 {
                let amps = spent / self.capacity * capacity_mah * 3.6 / dt;
                self.current_a += (amps - self.current_a) * dt / (CURRENT_TAU_S + dt);
            }
        }
        self.last_us = Some(now_us);
    }

    /// What the battery has given so far, scenario energy units: the vehicle's
    /// energy, each part of it times the drain multiplier of its moment.
    pub fn drawn(&self) -> f64 {
        self.drawn
    }

    /// The share of the capacity drawn (above 1 once overdrawn).
    pub fn consumed_fraction(&self) -> f64 {
        self.drawn / self.capacity
    }

    pub fn consumed_mah(&self, capacity_mah: f64) -> f64 {
        self.consumed_fraction() * capacity_mah
    }

    pub fn remaining_pct(&self) -> f64 {
        (100.0 * (1.0 - self.consumed_fraction())).clamp(0.0, 100.0)
    }

    /// The resting voltage of the pack.
    pub fn voltage_v(&self) -> f64 {
        let soc = (1.0 - self.consumed_fraction()).clamp(0.0, 1.0);
        let cell = CELL_CURVE
            .windows(2)
            .find(|w| soc <= w[1].0)
            .map_or(CELL_CURVE[CELL_CURVE.len() - 1].1, |w| w[0].1 + (w[1].1 - w[0].1) * (soc - w[0].0) / (w[1].0 - w[0].0));
        cell * CELLS
    }

    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    /// The level newly reached at `now_us`, if any (ask only while armed, as
    /// ArduPilot checks its failsafes only then). Critical comes before low, as
    /// in AP_BattMonitor, and a level is reported once.
    pub fn check(&mut self, now_us: u64, t: &Thresholds) -> Option<Level> {
        let volts = self.voltage_v();
        let left_mah = t.capacity_mah - self.consumed_mah(t.capacity_mah);
        let timer_us = (t.low_timer_s.max(0.0) * 1e6) as u64;
        let held = |since: &mut Option<u64>, below: bool| -> bool {
            if !below {
                *since = None;
                return false;
            }
            let start = *since.get_or_insert(now_us);
            timer_us > 0 && now_us.saturating_sub(start) > timer_us
        };
        let crt_volt = held(&mut self.crt_volt_since_us, t.crt_volt > 0.0 && volts < t.crt_volt);
        let low_volt = held(&mut self.low_volt_since_us, t.low_volt > 0.0 && volts < t.low_volt);
        let level = if crt_volt || (t.crt_mah > 0.0 && left_mah < t.crt_mah) {
            Level::Critical
        } else if low_volt || (t.low_mah > 0.0 && left_mah < t.low_mah) {
            Level::Low
        } else {
            Level::None
        };
        if level > self.level {
            self.level = level;
            Some(level)
        } else {
            None
        }
    }

    /// The figures for BATTERY_STATUS and SYS_STATUS.
    pub fn report(&self, capacity_mah: f64) -> BatteryReport {
        let charge_state = match self.level {
            Level::None => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
            Level::Low => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
            Level::Critical => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL,
        };
        BatteryReport {
            voltage_mv: (self.voltage_v() * 1000.0).round().clamp(0.0, u16::MAX as f64 - 1.0) as u16,
            current_ca: (self.current_a * 100.0).round().clamp(0.0, i16::MAX as f64) as i16,
            remaining_pct: self.remaining_pct().round() as i8,
            consumed_mah: self.consumed_mah(capacity_mah).round().clamp(0.0, i32::MAX as f64) as i32,
            drawn: self.drawn,
            charge_state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Thresholds = Thresholds { capacity_mah: 5000.0, low_volt: 0.0, crt_volt: 0.0, low_mah: 1500.0, crt_mah: 500.0, low_timer_s: 10.0 };

    #[test]
    fn charge_voltage_and_current_follow_the_energy_drawn() {
        let mut b = Battery::new(2000.0);
        b.update(0, 0.0, 1.0, 5000.0);
        assert_eq!(b.remaining_pct(), 100.0);
        assert!((b.voltage_v() - 12.6).abs() < 1e-9);
        // 100 units in 1 s at 10 ms steps: 5 % of 5000 mAh = 250 mAh, 900 A.
        for i in 1..=100u64 {
            b.update(i * 10_000, i as f64, 1.0, 5000.0);
        }
        assert!((b.consumed_mah(5000.0) - 250.0).abs() < 1e-6);
        assert!((b.remaining_pct() - 95.0).abs() < 1e-9);
        assert!(b.current_a() > 500.0 && b.current_a() < 900.0, "filtered towards 900 A: {}", b.current_a());
        let mut last = b.voltage_v();
        for i in 101..=2100u64 {
            b.update(i * 10_000, i as f64, 1.0, 5000.0);
            assert!(b.voltage_v() <= last + 1e-12, "the voltage only sags");
            last = b.voltage_v();
        }
        assert_eq!(b.remaining_pct(), 0.0);
        assert!((b.voltage_v() - 9.9).abs() < 1e-9);
        assert!(b.consumed_mah(5000.0) > 5000.0, "overdrawn, as a monitor would count");
    }

    #[test]
    fn a_drain_multiplier_empties_it_faster() {
        let (mut a, mut b) = (Battery::new(2000.0), Battery::new(2000.0));
        for i in 0..=100u64 {
            a.update(i * 10_000, i as f64, 1.0, 5000.0);
            b.update(i * 10_000, i as f64, 3.0, 5000.0);
        }
        assert!((b.consumed_mah(5000.0) - 3.0 * a.consumed_mah(5000.0)).abs() < 1e-6);
    }

    #[test]
    fn each_level_is_reached_once_critical_first() {
        let mut b = Battery::new(1000.0);
        b.update(0, 0.0, 1.0, 5000.0);
        assert_eq!(b.check(0, &T), None);
        b.update(1, 701.0, 1.0, 5000.0); // 1495 mAh left
        assert_eq!(b.check(1, &T), Some(Level::Low));
        assert_eq!(b.check(2, &T), None, "once");
        b.update(3, 950.0, 1.0, 5000.0); // 250 mAh left
        assert_eq!(b.check(3, &T), Some(Level::Critical));
        let mut c = Battery::new(1000.0);
        c.update(0, 990.0, 1.0, 5000.0);
        assert_eq!(c.check(0, &T), Some(Level::Critical), "straight to critical");
        assert_eq!(c.check(1, &T), None);
        assert_eq!(c.report(5000.0).charge_state, MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL);
    }

    #[test]
    fn a_low_voltage_counts_after_the_timer() {
        let t = Thresholds { low_mah: 0.0, crt_mah: 0.0, low_volt: 10.5, ..T };
        let mut b = Battery::new(1000.0);
        b.update(0, 960.0, 1.0, 5000.0); // 4 % left: about 10.3 V
        assert!(b.voltage_v() < 10.5);
        assert_eq!(b.check(0, &t), None);
        assert_eq!(b.check(10_000_000, &t), None);
        assert_eq!(b.check(10_000_001, &t), Some(Level::Low));
    }
}
