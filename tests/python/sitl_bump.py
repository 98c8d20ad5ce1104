"""Driving the UGV into the UAV parked beside it crashes both: each hears what it hit."""
from sitl_common import VALVE_YARD_ORIGIN, Client, args, check, mavlink, sim_timeout

uav_port, ugv_port, speedup = args()
uav = Client(uav_port, 1)
check(uav.heartbeat() is not None, "no UAV heartbeat")
ugv = Client(ugv_port, 2)
check(ugv.heartbeat() is not None, "no UGV heartbeat")
ugv.request_streams(5)
ugv.locate(*VALVE_YARD_ORIGIN)  # goto_ned below is in the yard's NED frame
ugv.set_mode(15)
ugv.arm()
# The UGV starts at ENU (3, 3), the UAV on the ground at (3, 5.5): drive 3 m north (NED x).
ugv.goto_ned(6.0, 3.0, 0.0)
st = ugv.statustext("Crash: hit uav", sim_timeout(15, speedup))
check(st is not None, "the UGV did not hear it hit the UAV")
check(st.severity == mavlink.MAV_SEVERITY_CRITICAL, "severity %d" % st.severity)
st = uav.statustext("Crash: hit ugv", 5.0)
check(st is not None, "the UAV did not hear it was hit by the UGV")
hb = ugv.recv("HEARTBEAT", 5.0, lambda h: not (h.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
check(hb is not None, "the UGV is still armed after the crash")
print("OK")
