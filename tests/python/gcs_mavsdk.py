"""MAVSDK flying the SITL's UAV as a GCS would: arm, take-off, goto_location
(DO_REPOSITION), a mission uploaded and flown (AUTO), RTL, land. Every step must
be accepted and flown: positions are checked in geodetic terms (from
GLOBAL_POSITION_INT), relative to the home MAVSDK reads.

MAVSDK is the `mavsdk` package (v4: the native MAVSDK library, in-process; no
mavsdk_server). It connects with `udpout://127.0.0.1:UAV_PORT` (loopback only).

argv: UAV_PORT UGV_PORT SPEEDUP"""
import asyncio
import math
import sys
import time

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.plugins.mission_raw import MissionItem as MissionRawItem
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from sitl_common import check, fail

EARTH_R = 6378137.0

uav_port, speedup = int(sys.argv[1]), float(sys.argv[3])


def wall(sim_s, margin=15.0):
    """Wall seconds to allow for `sim_s` simulated seconds."""
    return sim_s / speedup + margin


class Frame:
    """East/north metres from home <-> lat/lon (flat earth, as over a yard)."""

    def __init__(self, home):
        self.lat0, self.lon0, self.alt0 = home.latitude_deg, home.longitude_deg, home.absolute_altitude_m

    def en(self, lat, lon):
        e = math.radians(lon - self.lon0) * EARTH_R * math.cos(math.radians(self.lat0))
        n = math.radians(lat - self.lat0) * EARTH_R
        return e, n

    def latlon(self, e, n):
        lat = self.lat0 + math.degrees(n / EARTH_R)
        lon = self.lon0 + math.degrees(e / (EARTH_R * math.cos(math.radians(self.lat0))))
        return lat, lon


async def wait_for(what, timeout, probe):
    """Polls `probe` (an async callable returning a truthy value when done)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        got = await probe()
        if got:
            return got
        await asyncio.sleep(0.1)
    fail("timed out waiting for " + what)


async def main():
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        print("MAVSDK %s" % await mavsdk.version(), flush=True)
        await mavsdk.add_any_connection("udpout://127.0.0.1:%d" % uav_port)
        drone = await mavsdk.first_autopilot(timeout_s=30.0)
        check(drone is not None, "no autopilot found")
        check(await drone.get_system_id() == 1, "system %d" % await drone.get_system_id())
        print("autopilot: system 1, %s" % await drone.autopilot_type(), flush=True)
        action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
        # ArduPilot Copter streams nothing until asked; MAVSDK asks only when told
        # (SET_MESSAGE_INTERVAL per message).
        rates = [("position", 10.0), ("home", 1.0), ("in_air", 2.0), ("landed_state", 2.0), ("gps_info", 1.0), ("battery", 1.0)]
        for name, hz in rates:
            await getattr(telemetry, "set_rate_" + name)(hz)

        async def position_and_home():
            p = await telemetry.position()
            return not math.isnan(p.latitude_deg) and (await telemetry.health()).is_home_position_ok

        await wait_for("a position and home", wall(30), position_and_home)
        home = await telemetry.home()
        f = Frame(home)
        print("home %.7f %.7f %.2f m" % (home.latitude_deg, home.longitude_deg, home.absolute_altitude_m), flush=True)

        async def where():
            p = await telemetry.position()
            e, n = f.en(p.latitude_deg, p.longitude_deg)
            return e, n, p.relative_altitude_m

        async def near(e, n, up, tol):
            pe, pn, pu = await where()
            return math.sqrt((pe - e) ** 2 + (pn - n) ** 2 + (pu - up) ** 2) < tol

        # Arm and take off (MAVSDK: GUIDED, arm, NAV_TAKEOFF).
        await action.set_takeoff_altitude(5.0)
        await action.arm()
        await action.takeoff()
        await wait_for("take-off to 5 m", wall(30), lambda: near(0, 0, 5.0, 0.5))
        print("took off: %.2f %.2f %.2f" % await where(), flush=True)

        # goto_location: DO_REPOSITION, AMSL altitude.
        lat, lon = f.latlon(0.0, 10.0)
        await action.goto_location(lat, lon, f.alt0 + 6.0, 0.0)
        await wait_for("goto 10 m north at 6 m", wall(40), lambda: near(0, 10.0, 6.0, 0.6))
        print("goto reached: %.2f %.2f %.2f" % await where(), flush=True)

        # A mission of three waypoints, flown in AUTO. MAVSDK's Mission plugin sends the
        # first waypoint as seq 0, which ArduPilot takes for home (so it would be skipped):
        # with ArduPilot, MissionRaw with home at seq 0 is MAVSDK's way.
        wps = [(8.0, 10.0, 6.0), (8.0, 2.0, 5.0), (2.0, 2.0, 4.0)]
        raw_mission = MissionRawAsync(drone)
        items = [MissionRawItem(0, 0, 16, 1, 1, 0.0, 0.0, 0.0, 0.0, int(f.lat0 * 1e7), int(f.lon0 * 1e7), f.alt0, 0)]
        for e, n, up in wps:
            la, lo = f.latlon(e, n)
            items.append(MissionRawItem(len(items), 3, 16, 0, 1, 0.0, 0.5, 0.0, float("nan"), round(la * 1e7), round(lo * 1e7), up, 0))
        await raw_mission.upload_mission(items)
        print("mission uploaded: home + %d waypoints" % len(wps), flush=True)
        raw = await raw_mission.download_mission()
        check(len(raw) == len(items), "downloaded %d raw items" % len(raw))
        check(raw[0].frame == 0 and abs(raw[0].z - f.alt0) < 0.5, "item 0 is not home: %s" % vars(raw[0]))
        check([(r.x, r.y) for r in raw[1:]] == [(i.x, i.y) for i in items[1:]], "downloaded waypoints differ")
        await raw_mission.start_mission()
        closest = [float("inf")] * len(wps)
        deadline = time.monotonic() + wall(120)
        while time.monotonic() < deadline:
            pe, pn, pu = await where()
            for i, (e, n, up) in enumerate(wps):
                closest[i] = min(closest[i], math.sqrt((pe - e) ** 2 + (pn - n) ** 2 + (pu - up) ** 2))
            progress = await raw_mission.mission_progress()
            # MAVSDK counts home: current == total once the last item is done.
            if progress.total == len(items) and progress.current == progress.total:
                break
            await asyncio.sleep(0.05)
        else:
            fail("mission never finished: closest %s, progress %s" % (closest, vars(await raw_mission.mission_progress())))
        print("mission flown: item %d of %d, closest approach per waypoint %s" % (progress.current, progress.total, ["%.2f" % c for c in closest]), flush=True)
        check(all(c < 1.0 for c in closest), "a waypoint was missed: %s" % closest)
        check(await near(*wps[-1], 1.0), "not at the last waypoint: %.2f %.2f %.2f" % await where())

        # RTL: climbs, comes home (and would land there); land once over home.
        await action.return_to_launch()

        async def over_home():
            e, n, _ = await where()
            return math.hypot(e, n) < 0.5

        await wait_for("RTL over home", wall(90), over_home)
        print("RTL over home: %.2f %.2f %.2f" % await where(), flush=True)
        await action.land()

        async def landed():
            return not await telemetry.in_air()

        await wait_for("landing", wall(90), landed)
        e, n, up = await where()
        print("landed: %.2f %.2f %.2f" % (e, n, up), flush=True)
        check(math.hypot(e, n) < 0.6 and abs(up) < 0.3, "landed away from home")
    print("OK", flush=True)


asyncio.run(main())
