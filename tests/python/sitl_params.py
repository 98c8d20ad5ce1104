"""The parameter protocol (list, read, set read back), FTP NAK, empty
missions, and an unknown command answered UNSUPPORTED."""
from sitl_common import Client, args, check, mavlink

uav_port, ugv_port, speedup = args()
uav = Client(uav_port, 1)
check(uav.heartbeat() is not None, "no heartbeat")

uav.m.mav.param_request_list_send(1, 1)
seen = {}
count = None
while True:
    p = uav.recv("PARAM_VALUE", 5.0)
    if p is None:
        break
    count = p.param_count
    seen[p.param_index] = (p.param_id, p.param_value)
    if len(seen) == count:
        break
check(count is not None and len(seen) == count, "got %d of %s parameters" % (len(seen), count))
names = {v[0] for v in seen.values()}
for n in ["DISARM_DELAY", "GRIP_ENABLE", "WPNAV_SPEED", "ARMING_CHECK", "SYSID_THISMAV"]:
    check(n in names, "parameter %s missing" % n)
print("params: %d" % count)

uav.m.mav.param_set_send(1, 1, b"DISARM_DELAY", 0, mavlink.MAV_PARAM_TYPE_INT8)
p = uav.recv("PARAM_VALUE", 5.0, lambda p: p.param_id == "DISARM_DELAY")
check(p is not None and p.param_value == 0, "set echo: %s" % p)
uav.m.mav.param_request_read_send(1, 1, b"DISARM_DELAY", -1)
p = uav.recv("PARAM_VALUE", 5.0, lambda p: p.param_id == "DISARM_DELAY")
check(p is not None and p.param_value == 0, "read back: %s" % p)
uav.m.mav.param_request_read_send(1, 1, b"", 0)
p = uav.recv("PARAM_VALUE", 5.0, lambda p: p.param_index == 0)
check(p is not None, "read by index")

# FTP open of @PARAM/param.pck: NAK FileNotFound.
payload = bytearray(251)
payload[0:2] = (1).to_bytes(2, "little")
payload[3] = 4  # OpenFileRO
name = b"@PARAM/param.pck"
payload[4] = len(name)
payload[12 : 12 + len(name)] = name
uav.m.mav.file_transfer_protocol_send(0, 1, 1, payload)
f = uav.recv("FILE_TRANSFER_PROTOCOL", 5.0)
check(f is not None and f.payload[3] == 129 and f.payload[12] == 10, "FTP NAK: %s" % (f and list(f.payload[:13])))

for mt in (0, 1, 2):
    uav.m.mav.mission_request_list_send(1, 1, mt)
    c = uav.recv("MISSION_COUNT", 5.0, lambda c: c.mission_type == mt)
    check(c is not None and c.count == 0, "mission type %d count %s" % (mt, c))

# An unknown command (a real number nobody implements here) and a made-up one.
ack = uav.command(mavlink.MAV_CMD_DO_DIGICAM_CONTROL, [])
check(ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED, "DIGICAM: %s" % ack)
check(ack.target_system == 255 and ack.target_component == 190, "ack addressed to %d/%d" % (ack.target_system, ack.target_component))
ack = uav.command(45678, [])
check(ack is not None and ack.result == mavlink.MAV_RESULT_UNSUPPORTED, "45678: %s" % ack)
print("OK")
