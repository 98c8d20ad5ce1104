"""MAVProxy flying a mission file on the UAV, as a user would at its console
(pexpect): `wp load` of a QGC WPL 110 file (take-off, three waypoints, RTL), `wp
list` to read it back, `mode guided`, `arm throttle`, `mode auto`. A pymavlink
watcher on the same UDP port checks that each item is reached
(MISSION_ITEM_REACHED 1..5, in order) where the file puts it: positions in
geodetic terms (GLOBAL_POSITION_INT against the file's lat/lon), altitudes above
home, and that the RTL item lands the copter back at home.

argv: UAV_PORT UGV_PORT SPEEDUP WORKDIR"""
import math
import os
import sys
import time

import pexpect

from sitl_common import Client, args, check, fail, sim_timeout

uav_port, ugv_port, speedup = args()
workdir = sys.argv[4]
here = os.path.dirname(os.path.abspath(__file__))
plan = os.path.join(here, "..", "data", "gcs_mission.waypoints")
R = 6378137.0


def read_plan(path):
    rows = []
    with open(path) as f:
        check(f.readline().strip() == "QGC WPL 110", "not a QGC WPL 110 file")
        for line in f:
            c = line.split()
            rows.append(dict(seq=int(c[0]), cmd=int(c[3]), lat=float(c[8]), lon=float(c[9]), alt=float(c[10])))
    return rows


def metres(lat0, lon0, lat, lon):
    """East, north metres of (lat, lon) from (lat0, lon0)."""
    return (math.radians(lon - lon0) * R * math.cos(math.radians(lat0)), math.radians(lat - lat0) * R)


items = read_plan(plan)
n = len(items)
bindir = os.path.dirname(sys.executable)
cmd = [
    os.path.join(bindir, "mavproxy.py"),
    "--master=tcp:127.0.0.1:%d" % uav_port,
    "--logfile=%s" % os.path.join(workdir, "mission.tlog"),
    "--state-basedir=%s" % workdir,
    "--streamrate=4",
]
child = pexpect.spawn(sys.executable, cmd, cwd=workdir, encoding="utf-8", timeout=30, env=dict(os.environ, MAVLINK20="1"))
seen = []


class Tee:
    """MAVProxy's console output, echoed and kept."""

    def write(self, s):
        seen.append(s)
        sys.stdout.write(s)

    def flush(self):
        sys.stdout.flush()


child.logfile_read = Tee()


def pump():
    """Reads what MAVProxy printed so far (so its console never blocks)."""
    try:
        while True:
            child.read_nonblocking(size=65536, timeout=0)
    except (pexpect.TIMEOUT, pexpect.EOF):
        pass


try:
    child.expect("online system 1", timeout=60)
    child.expect(["STABILIZE>", "Mode STABILIZE"], timeout=30)
    watcher = Client(uav_port, 1, source_system=254, source_component=191)
    check(watcher.heartbeat() is not None, "the watcher sees no heartbeat")
    gpi = watcher.recv("GLOBAL_POSITION_INT", 20, lambda g: g.lat != 0)
    check(gpi is not None, "no position")
    home_lat, home_lon = gpi.lat * 1e-7, gpi.lon * 1e-7

    # Console commands and what MAVProxy shows once each is done.
    steps = [
        ("wp load %s" % plan, ["Loaded %d waypoints" % n, "Flight plan received"]),
        ("wp list", ["Saved %d waypoints" % n]),
        ("mode guided", ["GUIDED>"]),
        ("arm throttle", ["ARMED"]),
        ("mode auto", ["AUTO>"]),
    ]
    for line, shown in steps:
        child.sendline(line)
        for part in shown:
            child.expect(part, timeout=30)

    # Every item reached in order, each where the file puts it.
    reached = []
    deadline = time.monotonic() + sim_timeout(150, speedup, margin=30)
    last = None
    while len(reached) < n - 1 and time.monotonic() < deadline:
        pump()
        m = watcher.recv(["MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT"], 1.0)
        if m is None:
            continue
        if m.get_type() == "GLOBAL_POSITION_INT":
            last = m
            continue
        if reached and m.seq == reached[-1]:
            continue
        check(m.seq == len(reached) + 1, "reached %d after %s" % (m.seq, reached))
        reached.append(m.seq)
        item = items[m.seq]
        pos = watcher.recv("GLOBAL_POSITION_INT", 5.0) or last
        e, n_ = metres(home_lat, home_lon, pos.lat * 1e-7, pos.lon * 1e-7)
        up = pos.relative_alt / 1000.0
        print("\nreached item %d (command %d) at E %.2f N %.2f up %.2f" % (m.seq, item["cmd"], e, n_, up))
        if item["cmd"] == 16:
            we, wn = metres(home_lat, home_lon, item["lat"], item["lon"])
            off = math.sqrt((e - we) ** 2 + (n_ - wn) ** 2 + (up - item["alt"]) ** 2)
            check(off < 1.2, "item %d reached %.2f m from where the file puts it" % (m.seq, off))
        elif item["cmd"] == 22:
            check(abs(up - item["alt"]) < 0.5 and math.hypot(e, n_) < 0.5, "take-off reached at %.2f %.2f %.2f" % (e, n_, up))
        elif item["cmd"] == 20:
            check(math.hypot(e, n_) < 0.6 and up < 0.3, "RTL ended at %.2f %.2f %.2f" % (e, n_, up))
    check(reached == list(range(1, n)), "reached %s of %d items" % (reached, n - 1))
    cur = watcher.recv("MISSION_CURRENT", 10.0, lambda c: c.seq == n - 1)
    check(cur is not None and cur.total == n - 1, "MISSION_CURRENT at the end: %s" % cur)
    pump()
    text = "".join(seen)
    for part in ["Mission: 1 Takeoff", "Reached command #3", "Mission complete"]:
        check(part in text, "MAVProxy never showed %r" % part)
except pexpect.exceptions.ExceptionPexpect as e:
    fail("MAVProxy: %s" % type(e).__name__)
finally:
    # Nothing more to check in MAVProxy: stop it (it takes long to quit on its own).
    child.close(force=True)
print("OK")
