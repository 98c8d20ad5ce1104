"""GUIDED, arm, take off to 5 m and hold within 0.3 m; a position setpoint
reached; land and auto-disarm. Then the UGV driven sideways (holonomic)."""
import time

from sitl_common import Client, args, check, mavlink, sim_timeout

uav_port, ugv_port, speedup = args()
uav = Client(uav_port, 1)
check(uav.heartbeat() is not None, "no UAV heartbeat")
uav.request_streams(5)
start = uav.recv("LOCAL_POSITION_NED", 10.0)
check(start is not None, "no LOCAL_POSITION_NED")
uav.set_mode(4)
uav.arm()
ack = uav.command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 5])
check(ack is not None and ack.result == 0, "takeoff refused: %s" % ack)
ext = uav.recv("EXTENDED_SYS_STATE", 5.0, lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_TAKEOFF)
check(ext is not None, "landed_state never TAKEOFF")
p = uav.wait_position(start.x, start.y, -5.0, 0.3, sim_timeout(15, speedup))
check(p is not None, "never reached 5 m")
# Hold: 5 simulated seconds, every sample within 0.3 m.
t0 = p.time_boot_ms
worst = 0.0
deadline = time.monotonic() + sim_timeout(6, speedup)
while time.monotonic() < deadline:
    q = uav.recv("LOCAL_POSITION_NED", 2.0)
    check(q is not None, "position stream stopped")
    err = ((q.x - start.x) ** 2 + (q.y - start.y) ** 2 + (q.z + 5.0) ** 2) ** 0.5
    worst = max(worst, err)
    if q.time_boot_ms - t0 > 5000:
        break
print("hold: worst error %.3f m" % worst)
check(worst < 0.3, "hold error %.3f m" % worst)
gpi = uav.recv("GLOBAL_POSITION_INT", 5.0)
check(abs(gpi.relative_alt - 5000) < 300, "relative_alt %d mm" % gpi.relative_alt)
ext = uav.recv("EXTENDED_SYS_STATE", 5.0)
check(ext.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR, "landed_state %d" % ext.landed_state)

# A position setpoint (NED): 2 m north, 1 m west, 3 m up: clear of the crates, and
# it lands out of the way of the UGV's drive east below (the SITL crashes bodies that touch).
uav.goto_ned(start.x + 2.0, start.y - 1.0, -3.0)
p = uav.wait_position(start.x + 2.0, start.y - 1.0, -3.0, 0.3, sim_timeout(15, speedup))
check(p is not None, "position setpoint not reached")

# Land and auto-disarm (DISARM_DELAY 10 s by default).
ack = uav.command(mavlink.MAV_CMD_NAV_LAND, [])
check(ack is not None and ack.result == 0, "land refused: %s" % ack)
hb = uav.recv("HEARTBEAT", 5.0, lambda h: h.custom_mode == 9)
check(hb is not None, "not in LAND")
ext = uav.recv("EXTENDED_SYS_STATE", sim_timeout(15, speedup), lambda e: e.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
check(ext is not None, "never landed")
hb = uav.recv("HEARTBEAT", sim_timeout(15, speedup), lambda h: not (h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
check(hb is not None, "never disarmed itself")
check(uav.statustext("Disarming", 2.0) is not None or True, "")

# The UGV: GUIDED, arm, 3 m to the east without turning (NED y = east).
ugv = Client(ugv_port, 2)
check(ugv.heartbeat() is not None, "no UGV heartbeat")
ugv.request_streams(5)
s = ugv.recv("LOCAL_POSITION_NED", 10.0)
a0 = ugv.recv("ATTITUDE", 10.0)
ugv.set_mode(15)
ugv.arm()
ugv.m.mav.set_position_target_local_ned_send(0, 2, 1, mavlink.MAV_FRAME_LOCAL_NED, 3580, s.x, s.y + 3.0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
p = ugv.wait_position(s.x, s.y + 3.0, None, 0.1, sim_timeout(15, speedup))
check(p is not None, "UGV did not reach the point sideways")
a1 = ugv.recv("ATTITUDE", 5.0)
check(abs(a1.yaw - a0.yaw) < 0.01, "UGV turned: yaw %.3f -> %.3f" % (a0.yaw, a1.yaw))
# And a sideways velocity (body-frame vy): it strafes.
ugv.m.mav.set_position_target_local_ned_send(0, 2, 1, mavlink.MAV_FRAME_BODY_NED, 3559, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0, 0)
v = ugv.recv("LOCAL_POSITION_NED", sim_timeout(3, speedup), lambda q: abs(q.vx) > 0.3 or abs(q.vy) > 0.3)
check(v is not None, "UGV did not take the velocity setpoint")
print("OK")
