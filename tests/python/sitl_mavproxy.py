"""MAVProxy driving the UAV as a user would, with console commands on its
standard input (pexpect): mode guided, arm throttle, takeoff 5. A second
client (pymavlink, on the same UDP port as anyone else) watches it reach
5 m. MAVProxy's tlog must then decode with mavlogdump.

argv: UAV_PORT UGV_PORT SPEEDUP WORKDIR"""
import os
import subprocess
import sys
import time

import pexpect

from sitl_common import Client, args, check, fail, sim_timeout

uav_port, ugv_port, speedup = args()
workdir = sys.argv[4]
bindir = os.path.dirname(sys.executable)
tlog = os.path.join(workdir, "flight.tlog")
mavproxy = os.path.join(bindir, "mavproxy.py")
cmd = [
    mavproxy,
    "--master=tcp:127.0.0.1:%d" % uav_port,
    "--logfile=%s" % tlog,
    "--state-basedir=%s" % workdir,
    "--streamrate=4",
]
child = pexpect.spawn(sys.executable, cmd, cwd=workdir, encoding="utf-8", timeout=30, env=dict(os.environ, MAVLINK20="1"))
child.logfile_read = sys.stdout
try:
    child.expect("online system 1", timeout=60)
    child.expect(["STABILIZE>", "Mode STABILIZE"], timeout=30)
    child.sendline("mode guided")
    child.expect("GUIDED>", timeout=30)
    child.sendline("arm throttle")
    child.expect("ARMED", timeout=30)
    child.sendline("takeoff 5")
    child.expect("TAKEOFF: ACCEPTED|NAV_TAKEOFF: ACCEPTED|Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED", timeout=30)
    watcher = Client(uav_port, 1, source_system=254, source_component=191)
    check(watcher.heartbeat() is not None, "the watcher sees no heartbeat")
    gpi = watcher.recv("GLOBAL_POSITION_INT", sim_timeout(20, speedup), lambda g: g.relative_alt > 4800)
    check(gpi is not None, "MAVProxy's takeoff never reached 5 m")
    print("\nreached %.2f m" % (gpi.relative_alt / 1000.0))
    # Hover a moment so MAVProxy's tlog holds the whole climb.
    settled = watcher.recv("GLOBAL_POSITION_INT", sim_timeout(10, speedup), lambda g: g.relative_alt > 4950)
    check(settled is not None, "never settled at 5 m")
    time.sleep(1.0)
    # Let MAVProxy log a little of the hover, then quit.
    child.sendline("status")
    child.expect("GLOBAL_POSITION_INT", timeout=30)
    # End of input quits MAVProxy (unless requireexit is set).
    child.sendeof()
    child.expect(pexpect.EOF, timeout=30)
except pexpect.exceptions.ExceptionPexpect as e:
    fail("MAVProxy: %s" % type(e).__name__)
finally:
    if child.isalive():
        child.terminate(force=True)

check(os.path.getsize(tlog) > 0, "empty tlog")
dump = subprocess.run(
    [sys.executable, os.path.join(bindir, "mavlogdump.py"), "--types", "HEARTBEAT,GLOBAL_POSITION_INT", tlog],
    capture_output=True, text=True, timeout=120,
)
check(dump.returncode == 0, "mavlogdump failed: %s" % dump.stderr[-500:])
lines = dump.stdout.splitlines()
check(any("HEARTBEAT" in l for l in lines), "no HEARTBEAT in the tlog dump")
alts = [l for l in lines if "GLOBAL_POSITION_INT" in l and "relative_alt" in l]
check(alts, "no GLOBAL_POSITION_INT in the tlog dump")
best = max(int(l.split("relative_alt : ")[1].split(",")[0]) for l in alts)
check(best > 4800, "tlog's highest relative_alt %d mm" % best)
print("tlog: %d lines, highest relative_alt %d mm" % (len(lines), best))
print("OK")
