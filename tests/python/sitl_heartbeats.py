"""Both vehicles' heartbeats: types, autopilot, modes, flags; the standard
streams at the requested rates (measured in simulated time)."""
from sitl_common import Client, args, check, fail, mavlink

uav_port, ugv_port, speedup = args()
uav = Client(uav_port, 1)
ugv = Client(ugv_port, 2)

hb = uav.heartbeat()
check(hb is not None, "no heartbeat from the UAV")
check(hb.type == mavlink.MAV_TYPE_QUADROTOR, "UAV type %d" % hb.type)
check(hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, "UAV autopilot %d" % hb.autopilot)
check(hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, "UAV custom mode flag")
check(hb.custom_mode == 0, "UAV boots in STABILIZE, got %d" % hb.custom_mode)
check(uav.m.flightmode == "STABILIZE", "pymavlink names the mode %s" % uav.m.flightmode)
check(hb.mavlink_version == 3, "mavlink_version")

hb = ugv.heartbeat()
check(hb is not None, "no heartbeat from the UGV")
check(hb.type == mavlink.MAV_TYPE_GROUND_ROVER, "UGV type %d" % hb.type)
check(hb.custom_mode == 0, "UGV boots in MANUAL, got %d" % hb.custom_mode)
check(ugv.m.flightmode == "MANUAL", "pymavlink names the mode %s" % ugv.m.flightmode)
ugv.set_mode(15)
check(ugv.m.flightmode == "GUIDED", "rover GUIDED shows as %s" % ugv.m.flightmode)

# Streams: ATTITUDE (EXTRA1) at 10 Hz via the legacy request, GLOBAL_POSITION_INT
# at 5 Hz via SET_MESSAGE_INTERVAL; rates measured over 10 simulated seconds.
uav.m.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 10, 1)
ack = uav.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 200000])
check(ack is not None and ack.result == 0, "SET_MESSAGE_INTERVAL: %s" % ack)
ack = uav.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, [mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT])
check(ack is not None and ack.result == 0, "GET_MESSAGE_INTERVAL ack")
mi = uav.recv("MESSAGE_INTERVAL", 5.0)
check(mi is not None and mi.interval_us == 200000, "MESSAGE_INTERVAL %s" % mi)

counts = {"ATTITUDE": [], "GLOBAL_POSITION_INT": []}
first = uav.recv(["ATTITUDE", "GLOBAL_POSITION_INT"], 5.0)
check(first is not None, "no streams after the request")
t0 = first.time_boot_ms
import time

deadline = time.monotonic() + 10.0 / speedup + 10.0
while time.monotonic() < deadline:
    m = uav.recv(["ATTITUDE", "GLOBAL_POSITION_INT"], 1.0)
    if m is None:
        continue
    if m.time_boot_ms - t0 > 10000:
        break
    counts[m.get_type()].append(m.time_boot_ms)
att, gpi = len(counts["ATTITUDE"]), len(counts["GLOBAL_POSITION_INT"])
print("over 10 simulated s: ATTITUDE %d, GLOBAL_POSITION_INT %d" % (att, gpi))
check(90 <= att <= 110, "ATTITUDE at 10 Hz: %d in 10 s" % att)
check(45 <= gpi <= 55, "GLOBAL_POSITION_INT at 5 Hz: %d in 10 s" % gpi)

# The rest of the standard set arrives after REQUEST_DATA_STREAM ALL.
uav.request_streams(4)
for t in ["SYS_STATUS", "LOCAL_POSITION_NED", "GPS_RAW_INT", "VFR_HUD", "EXTENDED_SYS_STATE",
          "BATTERY_STATUS", "HOME_POSITION", "SYSTEM_TIME", "NAMED_VALUE_FLOAT"]:
    m = uav.recv(t, 10.0)
    check(m is not None, "no %s" % t)
gps = uav.recv("GPS_RAW_INT", 5.0)
check(gps.fix_type >= 3, "GPS fix %d" % gps.fix_type)
ss = uav.recv("SYS_STATUS", 5.0)
check(ss.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK, "pre-arm health bit")
ack = uav.command(mavlink.MAV_CMD_REQUEST_MESSAGE, [mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION])
check(ack is not None and ack.result == 0, "REQUEST_MESSAGE AUTOPILOT_VERSION ack")
av = uav.recv("AUTOPILOT_VERSION", 5.0)
check(av is not None and av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2, "AUTOPILOT_VERSION")
ts = uav.m.mav.timesync_send(0, 123456789)
t = uav.recv("TIMESYNC", 5.0, lambda m: m.ts1 == 123456789 and m.tc1 > 0)
check(t is not None, "TIMESYNC reply")
print("OK")
