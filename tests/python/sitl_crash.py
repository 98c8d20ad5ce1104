"""Flying into an obstacle crashes the UAV: STATUSTEXT CRITICAL, disarmed."""
from sitl_common import VALVE_YARD_ORIGIN, Client, args, check, mavlink, sim_timeout

uav_port, ugv_port, speedup = args()
uav = Client(uav_port, 1)
check(uav.heartbeat() is not None, "no heartbeat")
uav.request_streams(5)
uav.locate(*VALVE_YARD_ORIGIN)  # goto_ned below is in the yard's NED frame
uav.set_mode(4)
uav.arm()
ack = uav.command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 2])
check(ack is not None and ack.result == 0, "takeoff: %s" % ack)
check(uav.recv("LOCAL_POSITION_NED", sim_timeout(10, speedup), lambda p: p.z < -1.8) is not None, "climb")
# crates_a: ENU x 6..8, y 8..12, z 0..3 -> aim at its middle (NED 10, 7, -2).
uav.goto_ned(10.0, 7.0, -2.0)
st = uav.statustext("Crash: hit crates_a", sim_timeout(15, speedup))
check(st is not None, "no crash message")
check(st.severity == mavlink.MAV_SEVERITY_CRITICAL, "severity %d" % st.severity)
hb = uav.recv("HEARTBEAT", 5.0, lambda h: not (h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
check(hb is not None, "still armed after the crash")
check(hb.system_status == mavlink.MAV_STATE_CRITICAL, "system_status %d" % hb.system_status)
ack = uav.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1])
check(ack is not None and ack.result == mavlink.MAV_RESULT_FAILED, "re-arming after a crash must fail: %s" % ack)
print("OK")
