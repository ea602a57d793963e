#!/usr/bin/env python3
"""A small pymavlink ground station used by sitl/tests/it.rs against scanplan-sitl.

Usage: gcs.py SCENARIO PORT PERSONALITY
  SCENARIO     flight | drop_first | cancel | params | offboard
  PORT         UDP port the emulator listens on (udpin:127.0.0.1:PORT)
  PERSONALITY  px4 | ardupilot

Prints one line `RESULT {json}` and exits 0 on success; on failure prints `FAIL reason`
and exits 1. Every wait is bounded.
"""
import json
import math
import os
import sys
import time

os.environ["MAVLINK20"] = "1"  # pymavlink speaks MAVLink 1 unless told otherwise.
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink
HOME_LAT, HOME_LON, HOME_ALT = 47.655, -122.308, 30.0


class Fail(Exception):
    pass


def offset(n_m, e_m):
    """lat/lon degE7 of a point n, e metres from home (flat earth; good to cm here)."""
    lat = HOME_LAT + math.degrees(n_m / 6367000.0)
    lon = HOME_LON + math.degrees(e_m / (6388000.0 * math.cos(math.radians(HOME_LAT))))
    return int(round(lat * 1e7)), int(round(lon * 1e7))


class Gcs:
    def __init__(self, port, personality):
        self.personality = personality
        self.m = mavutil.mavlink_connection(
            "udpout:127.0.0.1:%d" % port, source_system=255, source_component=190, dialect="common"
        )
        self.statustexts = []
        self.reached = []
        self.captures = []
        self.last_hb = None

    def send_hb(self):
        self.m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, timeout=0.2):
        msg = self.m.recv_match(blocking=True, timeout=timeout)
        if msg is None:
            return None
        t = msg.get_type()
        if t == "STATUSTEXT":
            self.statustexts.append(msg.text)
        elif t == "MISSION_ITEM_REACHED":
            self.reached.append(msg.seq)
        elif t == "CAMERA_IMAGE_CAPTURED":
            self.captures.append(msg.image_index)
        elif t == "HEARTBEAT" and msg.get_srcSystem() == 1:
            self.last_hb = msg
        return msg

    def wait(self, pred, timeout, what):
        end = time.time() + timeout
        while time.time() < end:
            msg = self.recv()
            if msg is not None and pred(msg):
                return msg
        raise Fail("timeout waiting for " + what)

    def connect(self):
        end = time.time() + 5
        while time.time() < end:
            self.send_hb()
            msg = self.recv(0.3)
            if msg is not None and msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1:
                return msg
        raise Fail("no HEARTBEAT from the vehicle")

    def command(self, cmd, p, timeout=2.0, confirmation=0):
        self.m.mav.command_long_send(1, 1, cmd, confirmation, *p)
        ack = self.wait(
            lambda x: x.get_type() == "COMMAND_ACK" and x.command == cmd, timeout, "ACK of %d" % cmd
        )
        return ack.result

    # ---- mission protocol ------------------------------------------------------------
    def upload(self, items, mission_type=0, drop_first=False, cancel_at=None):
        """Answers the vehicle's requests. Returns (ack result, request log, seconds between
        the ignored first request and its re-request)."""
        self.m.mav.mission_count_send(1, 1, len(items), mission_type)
        log = []
        first_ignored_at = None
        rerequest_delay = None
        end = time.time() + 20
        while time.time() < end:
            msg = self.recv()
            if msg is None:
                continue
            t = msg.get_type()
            if t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                log.append((t, msg.seq))
                if drop_first and msg.seq == 0 and first_ignored_at is None:
                    first_ignored_at = time.time()
                    continue  # pretend the request never arrived
                if first_ignored_at is not None and rerequest_delay is None and msg.seq == 0:
                    rerequest_delay = time.time() - first_ignored_at
                if cancel_at is not None and msg.seq == cancel_at:
                    self.m.mav.mission_ack_send(1, 1, M.MAV_MISSION_OPERATION_CANCELLED, mission_type)
                    return ("cancelled", log, rerequest_delay)
                it = items[msg.seq]
                self.m.mav.mission_item_int_send(
                    1, 1, msg.seq, it["frame"], it["command"], 0, 1,
                    it["p"][0], it["p"][1], it["p"][2], it["p"][3],
                    it["x"], it["y"], it["z"], mission_type,
                )
            elif t == "MISSION_ACK":
                return (msg.type, log, rerequest_delay)
        raise Fail("upload did not finish")

    def download(self, mission_type=0):
        self.m.mav.mission_request_list_send(1, 1, mission_type)
        cnt = self.wait(lambda x: x.get_type() == "MISSION_COUNT", 3, "MISSION_COUNT")
        items = []
        for seq in range(cnt.count):
            for _attempt in range(5):
                self.m.mav.mission_request_int_send(1, 1, seq, mission_type)
                try:
                    it = self.wait(
                        lambda x: x.get_type() == "MISSION_ITEM_INT" and x.seq == seq, 1.5, "item %d" % seq
                    )
                    break
                except Fail:
                    continue
            else:
                raise Fail("item %d never came" % seq)
            items.append(
                {
                    "frame": it.frame, "command": it.command,
                    "p": [it.param1, it.param2, it.param3, it.param4],
                    "x": it.x, "y": it.y, "z": it.z,
                }
            )
        self.m.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED, mission_type)
        # Older pymavlink dialects lack the opaque_id extension.
        return items, getattr(cnt, "opaque_id", None)


def item(command, frame, p, x=0, y=0, z=0.0):
    return {"command": command, "frame": frame, "p": [float(v) for v in p], "x": x, "y": y, "z": float(z)}


def nan_none(v):
    return None if isinstance(v, float) and math.isnan(v) else v


def same(a, b, personality="px4"):
    """Downloaded item `a` equals uploaded `b`. ArduPilot stores location items in the
    non-INT frames: a waypoint uploaded in 6 / 5 comes back in 3 / 0."""
    frame = b["frame"]
    if personality == "ardupilot":
        frame = {M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL}.get(frame, frame)
    return a["frame"] == frame and all(
        a[k] == b[k] for k in ("command", "x", "y")
    ) and abs(a["z"] - b["z"]) < 1e-6 and [nan_none(v) for v in a["p"]] == [nan_none(v) for v in b["p"]]


REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MIS = M.MAV_FRAME_MISSION


def flight_mission(personality):
    a = offset(25.0, 0.0)
    b = offset(25.0, 15.0)
    nan = float("nan")
    body = [
        item(M.MAV_CMD_NAV_TAKEOFF, REL, [0, 0, 0, nan], 0, 0, 10),
        item(M.MAV_CMD_NAV_WAYPOINT, REL, [0, 1.5, 0, 90], a[0], a[1], 10),
        item(M.MAV_CMD_IMAGE_START_CAPTURE, MIS, [0, 0, 1, 0]),
        item(M.MAV_CMD_NAV_WAYPOINT, REL, [0, 2, 0, nan], b[0], b[1], 10),
        item(M.MAV_CMD_NAV_RETURN_TO_LAUNCH, MIS, [0, 0, 0, 0]),
    ]
    if personality == "ardupilot":
        home = item(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, [0, 0, 0, 0],
                    int(HOME_LAT * 1e7), int(HOME_LON * 1e7), HOME_ALT)
        return [home] + body  # seq 0 is home, then the same 5 items
    return body


def scenario_flight(g, personality):
    hb = g.connect()
    result = {"hb_type": hb.type, "hb_autopilot": hb.autopilot, "hb_base_mode": hb.base_mode,
              "hb_custom_mode": hb.custom_mode}
    # First thing: try to arm while GPS / EKF are still settling (must be refused).
    gps = g.wait(lambda x: x.get_type() == "GPS_RAW_INT", 3, "GPS_RAW_INT")
    result["fix_before_first_arm"] = gps.fix_type
    result["first_arm"] = g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
    # Capabilities: AUTOPILOT_VERSION via REQUEST_MESSAGE(148).
    g.m.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    av = g.wait(lambda x: x.get_type() == "AUTOPILOT_VERSION", 3, "AUTOPILOT_VERSION")
    result["capabilities"] = av.capabilities
    mission = flight_mission(personality)
    ack, log, _ = g.upload(mission)
    result["upload_ack"] = ack
    result["request_types"] = sorted(set(t for t, _ in log))
    down, opaque = g.download()
    result["download_count"] = len(down)
    result["opaque_id"] = opaque
    first = 1 if personality == "ardupilot" else 0
    result["download_identical"] = len(down) == len(mission) and all(
        same(x, y) for x, y in zip(down[first:], mission[first:])
    )
    result["download_frames"] = [x["frame"] for x in down]
    result["download_params"] = [[nan_none(v) for v in x["p"]] for x in down]
    if personality == "ardupilot":
        result["home_item"] = [down[0]["x"], down[0]["y"], down[0]["z"]]
    # Arm: refused until the pre-arm checks (GPS fix, EKF) settle, then accepted.
    end = time.time() + 20
    if personality == "ardupilot":
        # GUIDED before arming (AUTO is not armable on ArduPilot); needs a position estimate.
        guided = g.command(M.MAV_CMD_DO_SET_MODE, [1, 4, 0, 0, 0, 0, 0])
        while guided != M.MAV_RESULT_ACCEPTED and time.time() < end:
            time.sleep(0.2)
            guided = g.command(M.MAV_CMD_DO_SET_MODE, [1, 4, 0, 0, 0, 0, 0])
        result["guided_ack"] = guided
    arm = g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
    while arm != M.MAV_RESULT_ACCEPTED and time.time() < end:
        time.sleep(0.2)
        arm = g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
    result["arm"] = arm
    if personality == "ardupilot":
        result["takeoff"] = g.command(M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 10])
        g.wait(lambda x: x.get_type() == "GLOBAL_POSITION_INT" and x.relative_alt > 9500, 30, "takeoff")
        result["auto_ack"] = g.command(M.MAV_CMD_DO_SET_MODE, [1, 3, 0, 0, 0, 0, 0])
    else:
        result["takeoff"] = g.command(M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, nan_f(), nan_f(), HOME_ALT + 10])
        g.wait(lambda x: x.get_type() == "GLOBAL_POSITION_INT" and x.relative_alt > 9500, 30, "takeoff")
        result["start_ack"] = g.command(M.MAV_CMD_MISSION_START, [0, 0, 0, 0, 0, 0, 0])
    mission_hb = g.wait(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1
                        and x.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, 5, "armed heartbeat")
    result["mission_custom_mode"] = mission_hb.custom_mode
    # Fly until the vehicle disarms itself after landing at home.
    g.wait(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1
           and not (x.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED), 60, "landing and disarm")
    pos = g.wait(lambda x: x.get_type() == "GLOBAL_POSITION_INT", 3, "position")
    result["final_rel_alt_mm"] = pos.relative_alt
    result["final_lat"] = pos.lat
    result["final_lon"] = pos.lon
    result["reached"] = g.reached
    result["captures"] = g.captures
    cur = g.wait(lambda x: x.get_type() == "MISSION_CURRENT", 3, "MISSION_CURRENT")
    result["mission_state"] = cur.mission_state
    result["prearm_text"] = [t for t in g.statustexts if "Pre" in t or t.startswith("Arm: ")]
    return result


def nan_f():
    return float("nan")


def scenario_drop_first(g, personality):
    g.connect()
    first = 1 if personality == "ardupilot" else 0
    a = offset(10.0, 0.0)
    mission = [item(M.MAV_CMD_NAV_WAYPOINT, REL, [0, 0, 0, 0], a[0], a[1] + i, 10 + i) for i in range(4)]
    t0 = time.time()
    ack, log, delay = g.upload(mission, drop_first=True)
    down, _ = g.download()
    return {
        "ack": ack,
        "requests": [s for _, s in log],
        "rerequest_delay_s": delay,
        "upload_s": time.time() - t0,
        # ArduPilot reports its home as seq 0, whatever was uploaded there.
        "identical": len(down) == 4 and all(same(x, y, personality) for x, y in zip(down[first:], mission[first:])),
    }


def scenario_cancel(g, personality):
    g.connect()
    first = 1 if personality == "ardupilot" else 0
    old = [item(M.MAV_CMD_NAV_WAYPOINT, REL, [0, 0, 0, 0], *offset(5.0 * i, 0.0), 10) for i in range(3)]
    ack_old, _, _ = g.upload(old)
    _, opaque_old = g.download()
    new = [item(M.MAV_CMD_NAV_WAYPOINT, REL, [0, 0, 0, 0], *offset(0.0, 7.0 * i), 20) for i in range(5)]
    gcs_cancel, _, _ = g.upload(new, cancel_at=2)
    after_cancel, opaque_after_cancel = g.download()
    # The vehicle rejects an item in an unsupported frame mid-upload.
    bad = list(new)
    bad[2] = dict(new[2], frame=M.MAV_FRAME_BODY_FRD)
    vehicle_ack, _, _ = g.upload(bad)
    after_reject, _ = g.download()
    # Capacity: far more items than any store takes.
    g.m.mav.mission_count_send(1, 1, 60000, 0)
    no_space = g.wait(lambda x: x.get_type() == "MISSION_ACK", 3, "NO_SPACE ack").type
    after_nospace, _ = g.download()
    keep = lambda d: len(d) == 3 and all(same(x, y, personality) for x, y in zip(d[first:], old[first:]))
    return {
        "ack_old": ack_old,
        "gcs_cancel": gcs_cancel,
        "kept_after_gcs_cancel": keep(after_cancel),
        "opaque_unchanged": opaque_old == opaque_after_cancel,
        "vehicle_ack": vehicle_ack,
        "kept_after_vehicle_reject": keep(after_reject),
        "no_space": no_space,
        "kept_after_no_space": keep(after_nospace),
    }


def scenario_params(g, personality):
    """param_fetch_all, then param_set_send: accepted, out of range, unknown."""
    import struct
    g.connect()
    g.m.param_fetch_all()
    end = time.time() + 5
    count = None
    while time.time() < end:
        msg = g.recv(0.2)
        if msg is not None and msg.get_type() == "PARAM_VALUE":
            count = msg.param_count
        if count is not None and len(g.m.params) >= count:
            break
    names = sorted(g.m.params.keys())
    if personality == "px4":
        name, good, bad, ptype = "MPC_XY_CRUISE", 8.0, 99.0, M.MAV_PARAM_TYPE_REAL32
        # INT32 parameters travel bytewise: reinterpret the float's bits.
        gf = struct.unpack("<i", struct.pack("<f", g.m.params["GF_ACTION"]))[0]
    else:
        name, good, bad, ptype = "WPNAV_SPEED", 800.0, 5000.0, M.MAV_PARAM_TYPE_REAL32
        gf = g.m.params.get("FENCE_ACTION")

    def set_and_wait(value):
        g.m.param_set_send(name, value, ptype)
        msg = g.wait(lambda x: x.get_type() == "PARAM_VALUE" and x.param_id == name, 3, "PARAM_VALUE " + name)
        return msg.param_value

    after_good = set_and_wait(good)
    after_bad = set_and_wait(bad)
    g.m.param_set_send("NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
    unknown_echo = g.wait(lambda x: x.get_type() == "PARAM_VALUE" or x.get_type() == "STATUSTEXT", 1.0, "x") if personality == "px4" else None
    return {
        "count": count,
        "received": len(g.m.params),
        "names": names,
        "fence_action": gf,
        "after_good": after_good,
        "after_bad": after_bad,
        "unknown_reply": None if unknown_echo is None else unknown_echo.get_type(),
    }

# Position only: ignore velocity, acceleration, yaw and yaw rate.
POS_ONLY = (
    M.POSITION_TARGET_TYPEMASK_VX_IGNORE | M.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | M.POSITION_TARGET_TYPEMASK_VZ_IGNORE | M.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | M.POSITION_TARGET_TYPEMASK_AY_IGNORE | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | M.POSITION_TARGET_TYPEMASK_YAW_IGNORE | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
TOL_M = 0.5


def scenario_offboard(g, personality):
    """PX4: stream SET_POSITION_TARGET_LOCAL_NED at 10 Hz for >= 1 s, OFFBOARD, arm, fly to
    setpoints (the first one's altitude is the take-off). ArduPilot: GUIDED, arm, NAV_TAKEOFF,
    then one LOCAL_NED and one GLOBAL_INT target, each sent once. Both: land, disarm."""
    g.connect()
    g.wait(lambda x: x.get_type() == "HOME_POSITION" or (x.get_type() == "GPS_RAW_INT" and x.fix_type >= 3),
           10, "position estimate")
    state = {"target": None, "last_sent": 0.0, "pos": None}
    boot = time.time()

    def send_local(ned):
        g.m.mav.set_position_target_local_ned_send(
            int((time.time() - boot) * 1000), 1, 1, M.MAV_FRAME_LOCAL_NED, POS_ONLY,
            ned[0], ned[1], ned[2], 0, 0, 0, 0, 0, 0, 0, 0)

    def pump(timeout=0.05):
        """Receive; on PX4 keep streaming the current setpoint at 10 Hz."""
        if personality == "px4" and state["target"] is not None and time.time() - state["last_sent"] >= 0.1:
            send_local(state["target"])
            state["last_sent"] = time.time()
        msg = g.recv(timeout)
        if msg is not None and msg.get_type() == "LOCAL_POSITION_NED":
            state["pos"] = (msg.x, msg.y, msg.z)
        return msg

    def command(cmd, p, tries=40):
        res = None
        for _ in range(tries):
            g.m.mav.command_long_send(1, 1, cmd, 0, *p)
            end = time.time() + 1.0
            while time.time() < end:
                msg = pump()
                if msg is not None and msg.get_type() == "COMMAND_ACK" and msg.command == cmd:
                    res = msg.result
                    break
            if res == M.MAV_RESULT_ACCEPTED:
                return res
            time.sleep(0.2)
        return res

    def arrive(ned, timeout=30):
        end = time.time() + timeout
        while time.time() < end:
            pump()
            p = state["pos"]
            if p is not None and math.dist(p, ned) < TOL_M:
                return [round(v, 3) for v in p]
        raise Fail("never reached %s (at %s)" % (ned, state["pos"]))

    res = {}
    if personality == "px4":
        targets = [(0.0, 0.0, -5.0), (8.0, -4.0, -6.0), (-3.0, 6.0, -4.0)]
        # OFFBOARD before any setpoint stream must be refused.
        res["mode_ack_without_stream"] = command(M.MAV_CMD_DO_SET_MODE, [1, 6, 0, 0, 0, 0, 0], tries=1)
        state["target"] = targets[0]
        t0 = time.time()
        while time.time() - t0 < 1.2:
            pump()
        res["streamed_s"] = round(time.time() - t0, 2)
        res["mode_ack"] = command(M.MAV_CMD_DO_SET_MODE, [1, 6, 0, 0, 0, 0, 0])
        res["arm_ack"] = command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
        hb = g.wait(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1, 3, "heartbeat")
        res["custom_mode"] = hb.custom_mode
        res["reached"] = []
        for t in targets:
            state["target"] = t
            res["reached"].append(arrive(t))
        res["expected"] = [list(t) for t in targets]
        res["land_ack"] = command(M.MAV_CMD_NAV_LAND, [0, 0, 0, 0, float("nan"), float("nan"), 0])
        state["target"] = None  # stop streaming once LAND has taken over
    else:
        res["mode_ack"] = command(M.MAV_CMD_DO_SET_MODE, [1, 4, 0, 0, 0, 0, 0])
        res["arm_ack"] = command(M.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0])
        res["takeoff_ack"] = command(M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, 10])
        hb = g.wait(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1, 3, "heartbeat")
        res["custom_mode"] = hb.custom_mode
        res["reached"] = [arrive((0.0, 0.0, -10.0))]
        local = (8.0, -4.0, -10.0)
        send_local(local)
        res["reached"].append(arrive(local))
        lat, lon = offset(-3.0, 6.0)
        g.m.mav.set_position_target_global_int_send(
            int((time.time() - boot) * 1000), 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POS_ONLY,
            lat, lon, 12.0, 0, 0, 0, 0, 0, 0, 0, 0)
        res["reached"].append(arrive((-3.0, 6.0, -12.0)))
        res["expected"] = [[0.0, 0.0, -10.0], list(local), [-3.0, 6.0, -12.0]]
        res["land_ack"] = command(M.MAV_CMD_NAV_LAND, [0, 0, 0, 0, 0, 0, 0])
    g.wait(lambda x: x.get_type() == "HEARTBEAT" and x.get_srcSystem() == 1
           and not (x.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED), 60, "landing and disarm")
    pos = g.wait(lambda x: x.get_type() == "LOCAL_POSITION_NED", 3, "position")
    res["final_ned"] = [pos.x, pos.y, pos.z]
    res["tol_m"] = TOL_M
    return res


def main():
    scenario, port, personality = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    g = Gcs(port, personality)
    fn = {"flight": scenario_flight, "drop_first": scenario_drop_first, "cancel": scenario_cancel, "params": scenario_params, "offboard": scenario_offboard}[scenario]
    try:
        res = fn(g, personality)
    except Fail as e:
        print("FAIL %s; statustexts=%s" % (e, g.statustexts[-8:]))
        sys.exit(1)
    print("RESULT " + json.dumps(res))


if __name__ == "__main__":
    main()
