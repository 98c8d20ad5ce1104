"""Helpers for the SITL end-to-end scripts: a pymavlink client that keeps
itself known to the SITL (GCS heartbeat at 1 Hz) and bounded waits.

Every wait takes a wall-clock timeout; the scripts exit non-zero with a
"FAIL:" line when a check does not hold.
"""
import math
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

# The valve yard's geodetic origin (world/scenarios/valve_yard.toml): lat, lon, alt.
VALVE_YARD_ORIGIN = (45.8005, 15.9712, 120.0)


def fail(why):
    print("FAIL: " + why, flush=True)
    sys.exit(1)


def check(cond, why):
    if not cond:
        fail(why)


class Client:
    """A GCS-like pymavlink client of one SITL vehicle over UDP."""

    def __init__(self, port, sysid, source_system=255, source_component=190):
        self.sysid = sysid
        self.m = mavutil.mavlink_connection(
            "udpout:127.0.0.1:%d" % port, source_system=source_system, source_component=source_component
        )
        self.last_hb = 0.0
        # Where this vehicle's local NED frame (its EKF origin) stands in the
        # scenario's NED frame; zero until `locate`.
        self.origin_ned = (0.0, 0.0, 0.0)
        self.keepalive()

    def keepalive(self):
        now = time.monotonic()
        if now - self.last_hb >= 1.0:
            self.last_hb = now
            self.m.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, types, timeout, cond=None):
        """The next message of `types` from our vehicle satisfying `cond`, or None."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.keepalive()
            msg = self.m.recv_match(type=types, blocking=True, timeout=0.1)
            if msg is None or msg.get_srcSystem() != self.sysid:
                continue
            if cond is None or cond(msg):
                return msg
        return None

    def heartbeat(self, timeout=10.0):
        return self.recv("HEARTBEAT", timeout, lambda h: h.get_srcComponent() == 1)

    def command(self, cmd, params, timeout=5.0, tries=3):
        """Sends COMMAND_LONG (with retries) and returns the ACK's result, or None."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(tries):
            self.m.mav.command_long_send(self.sysid, 1, cmd, attempt, *p)
            ack = self.recv("COMMAND_ACK", timeout / tries, lambda a: a.command == cmd)
            if ack is not None:
                return ack
        return None

    def set_mode(self, mode, timeout=10.0):
        ack = self.command(mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode])
        check(ack is not None and ack.result == 0, "mode %d not accepted: %s" % (mode, ack))
        hb = self.recv("HEARTBEAT", timeout, lambda h: h.custom_mode == mode)
        check(hb is not None, "heartbeat never showed mode %d" % mode)

    def arm(self):
        ack = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1])
        check(ack is not None and ack.result == 0, "arming refused: %s" % ack)
        hb = self.recv("HEARTBEAT", 5.0, lambda h: h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        check(hb is not None, "heartbeat never showed ARMED")

    def request_streams(self, hz):
        self.m.mav.request_data_stream_send(self.sysid, 1, mavlink.MAV_DATA_STREAM_ALL, hz, 1)

    def locate(self, scenario_lat_deg, scenario_lon_deg, scenario_alt_m, timeout=10.0):
        """Asks for GPS_GLOBAL_ORIGIN (until it comes) and places this vehicle's local
        frame in the scenario's NED frame, as a companion does: from then on goto_ned
        and wait_position take scenario NED."""
        deadline = time.monotonic() + timeout
        origin = None
        while origin is None and time.monotonic() < deadline:
            self.m.mav.command_long_send(self.sysid, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 49, 0, 0, 0, 0, 0, 0)
            origin = self.recv("GPS_GLOBAL_ORIGIN", 1.0)
        check(origin is not None, "no GPS_GLOBAL_ORIGIN from system %d" % self.sysid)
        earth_m = 6378137.0
        north = math.radians(origin.latitude * 1e-7 - scenario_lat_deg) * earth_m
        east = math.radians(origin.longitude * 1e-7 - scenario_lon_deg) * earth_m * math.cos(math.radians(scenario_lat_deg))
        self.origin_ned = (north, east, scenario_alt_m - origin.altitude * 1e-3)

    def goto_ned(self, x, y, z):
        """A GUIDED position target at scenario NED (x, y, z)."""
        o = self.origin_ned
        self.m.mav.set_position_target_local_ned_send(
            0, self.sysid, 1, mavlink.MAV_FRAME_LOCAL_NED, 3576, x - o[0], y - o[1], z - o[2], 0, 0, 0, 0, 0, 0, 0, 0
        )

    def wait_position(self, x, y, z, tol, timeout, hold_s=0.0):
        """Waits until the position is within `tol` of scenario NED (x, y, z) (z ignored if None)."""
        o = self.origin_ned

        def near(p):
            dz = 0.0 if z is None else p.z + o[2] - z
            return ((p.x + o[0] - x) ** 2 + (p.y + o[1] - y) ** 2 + dz**2) ** 0.5 < tol

        return self.recv("LOCAL_POSITION_NED", timeout, near)

    def statustext(self, part, timeout):
        return self.recv("STATUSTEXT", timeout, lambda s: part in s.text)

    def named(self, name, timeout, cond=None):
        return self.recv("NAMED_VALUE_FLOAT", timeout, lambda n: n.name == name and (cond is None or cond(n.value)))


def args():
    """port_uav port_ugv speedup from argv."""
    check(len(sys.argv) >= 4, "usage: script BASE_PORT_UAV BASE_PORT_UGV SPEEDUP")
    return int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])


def sim_timeout(sim_s, speedup, margin=10.0):
    """Wall seconds to allow for `sim_s` simulated seconds."""
    return sim_s / speedup + margin
