"""The mission's couplings over the wire: land on the UGV, ride as it
drives, perch, lift it over the pipeline, set down, release; then grip and
turn the valve, with the angle reported."""
from sitl_common import VALVE_YARD_ORIGIN, Client, args, check, mavlink, sim_timeout

uav_port, ugv_port, speedup = args()
uav = Client(uav_port, 1)
ugv = Client(ugv_port, 2)
check(uav.heartbeat() is not None and ugv.heartbeat() is not None, "no heartbeats")
uav.request_streams(5)
ugv.request_streams(5)
T = lambda s: sim_timeout(s, speedup)  # noqa: E731
# Each vehicle's local frame starts where it booted: place both in the valve
# yard's frame (its geodetic origin), so the points below are scenario NED.
for c in (uav, ugv):
    c.locate(*VALVE_YARD_ORIGIN)

uav.m.mav.param_set_send(1, 1, b"DISARM_DELAY", 0, mavlink.MAV_PARAM_TYPE_INT8)
check(uav.recv("PARAM_VALUE", 5.0, lambda p: p.param_id == "DISARM_DELAY" and p.param_value == 0), "DISARM_DELAY 0")
q = ugv.recv("LOCAL_POSITION_NED", 10.0)
check(q is not None, "no LOCAL_POSITION_NED from the UGV")
g = type("Ned", (), {"x": q.x + ugv.origin_ned[0], "y": q.y + ugv.origin_ned[1]})
ugv.set_mode(15)
ugv.arm()
uav.set_mode(4)
uav.arm()
ack = uav.command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 2])
check(ack is not None and ack.result == 0, "takeoff: %s" % ack)
check(uav.wait_position(g.x + 2.5, g.y, -2.0, 0.4, T(10)) is not None, "takeoff to 2 m")

# Over the deck (NED: the UGV's x, y), then land on it.
uav.goto_ned(g.x, g.y, -1.5)
check(uav.wait_position(g.x, g.y, -1.5, 0.15, T(15)) is not None, "above the deck")
ack = uav.command(mavlink.MAV_CMD_NAV_LAND, [])
check(ack is not None and ack.result == 0, "land: %s" % ack)
check(uav.statustext("Landed on ugv", T(15)) is not None, "no 'Landed on ugv'")
ext = uav.recv("EXTENDED_SYS_STATE", 5.0, lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
check(ext is not None, "landed_state ON_GROUND on the deck")

# Ride: the UGV drives to the pipeline; the UAV's position follows.
ugv.goto_ned(3.0, 13.5, 0.0)
check(ugv.wait_position(3.0, 13.5, None, 0.15, T(20)) is not None, "UGV at the pipeline")
p = uav.wait_position(3.0, 13.5, -0.35, 0.45, 5.0)
check(p is not None, "the UAV rode along")

# Perch, take off with the UGV, fly over the pipeline (x = 15 east).
ack = uav.command(mavlink.MAV_CMD_DO_GRIPPER, [0, 1])
check(ack is not None and ack.result == 0, "grab: %s" % ack)
check(uav.statustext("grabbed UGV", T(3)) is not None, "perch")
uav.set_mode(4)
e0 = uav.named("energy", 5.0)
ack = uav.command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 2.5])
check(ack is not None and ack.result == 0, "lift-off: %s" % ack)
check(ugv.recv("LOCAL_POSITION_NED", T(10), lambda q: q.z < -1.5) is not None, "the UGV reports being lifted")
uav.goto_ned(3.0, 17.0, -2.85)
check(uav.wait_position(3.0, 17.0, -2.85, 0.3, T(20)) is not None, "carried over the pipeline")
e1 = uav.named("energy", 5.0)
check(e1.value - e0.value > 300, "carrying energy %.0f" % (e1.value - e0.value))
ack = uav.command(mavlink.MAV_CMD_DO_GRIPPER, [0, 0])
check(ack is not None and ack.result == mavlink.MAV_RESULT_FAILED, "release in the air must fail: %s" % ack)
ack = uav.command(mavlink.MAV_CMD_NAV_LAND, [])
check(ack is not None and ack.result == 0, "set down: %s" % ack)
check(ugv.recv("LOCAL_POSITION_NED", T(15), lambda q: abs(q.z) < 0.01) is not None, "UGV wheels down")
check(uav.recv("EXTENDED_SYS_STATE", T(5), lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND) is not None, "landed on the deck")
ack = uav.command(mavlink.MAV_CMD_DO_GRIPPER, [0, 0])
check(ack is not None and ack.result == 0, "release: %s" % ack)
check(uav.statustext("released UGV", T(3)) is not None, "released")

# The valve: hover with the UAV's centre at the grip point (ENU 27, 3, 1.8); the
# reported position is one radius (0.5 m) lower: NED 3, 27, -1.3. Grip, turn.
uav.set_mode(4)
ack = uav.command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 1.5])
check(ack is not None and ack.result == 0, "takeoff again: %s" % ack)
check(uav.recv("LOCAL_POSITION_NED", T(10), lambda q: q.z < -1.35) is not None, "up again")
ack = uav.command(mavlink.MAV_CMD_USER_1, [90, 2])
check(ack is not None and ack.result == mavlink.MAV_RESULT_FAILED, "turn without grip must fail: %s" % ack)
uav.goto_ned(3.0, 27.0, -1.3)
check(uav.wait_position(3.0, 27.0, -1.3, 0.1, T(15)) is not None, "at the grip point")
ack = uav.command(mavlink.MAV_CMD_DO_GRIPPER, [0, 1])
check(ack is not None and ack.result == 0, "grip valve: %s" % ack)
check(uav.statustext("grabbed valve", T(12)) is not None, "valve gripped")
ack = uav.command(mavlink.MAV_CMD_USER_1, [90, 0])
check(ack is not None and ack.result == 0, "turn: %s" % ack)
mid = uav.named("valve_deg", T(10), lambda v: 10 < v < 80)
check(mid is not None, "valve angle reported while turning")
check(uav.statustext("Valve turned to 90 deg", T(20)) is not None, "turn done")
check(uav.named("valve_deg", 5.0, lambda v: v == 90.0) is not None, "valve_deg 90")
bat = uav.recv("BATTERY_STATUS", 5.0)
en = uav.named("energy", 5.0)
check(abs(bat.energy_consumed - en.value) <= 60, "BATTERY_STATUS %d vs energy %.1f" % (bat.energy_consumed, en.value))
print("OK")
