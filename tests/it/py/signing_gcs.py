#!/usr/bin/env python3
"""A pymavlink ground station that signs (MAVLink 2 signing), used by tests/it/security.rs
against scanplan-sitl: an independent implementation of the signature format.

Usage: signing_gcs.py PORT MODE KEYHEX
  PORT    UDP port the emulator listens on (udpin:127.0.0.1:PORT)
  MODE    good     sign with KEYHEX and accept only correctly signed vehicle frames
          unsigned send unsigned frames (still verify the vehicle's with KEYHEX)
  KEYHEX  64 hex digits

Sends heartbeats, waits for a vehicle HEARTBEAT that passes pymavlink's signature check,
asks for AUTOPILOT_VERSION (MAV_CMD_REQUEST_MESSAGE 148) and uploads a 3-item mission.
Prints one line `RESULT {json}`; every wait is bounded.
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

M = mavutil.mavlink


def main():
    port, mode, keyhex = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    key = bytes.fromhex(keyhex)
    m = mavutil.mavlink_connection(
        "udpout:127.0.0.1:%d" % port, source_system=255, source_component=190, dialect="common"
    )
    # Verify the vehicle's frames with the key; unsigned ones are refused (no callback).
    m.setup_signing(key, sign_outgoing=(mode == "good"), allow_unsigned_callback=None, link_id=3)
    res = {"heartbeat": False, "autopilot_version": False, "mission_ack": None}
    sysid = compid = None

    def hb():
        m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)

    end = time.time() + 3.0
    last = 0.0
    while time.time() < end:
        if time.time() - last > 0.2:
            hb()
            last = time.time()
        msg = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.1)
        if msg is not None and msg.get_srcSystem() != 255:
            res["heartbeat"] = True
            sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
            break
    tgt = (sysid or 1, compid or 1)
    end = time.time() + 2.0
    last = 0.0
    while time.time() < end:
        if time.time() - last > 0.3:
            m.mav.command_long_send(tgt[0], tgt[1], M.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
            last = time.time()
        if m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=0.1) is not None:
            res["autopilot_version"] = True
            break
    # A 3-item mission: take-off and two waypoints near the emulator's default home.
    items = [
        (M.MAV_CMD_NAV_TAKEOFF, 476550000, -1223080000, 10.0),
        (M.MAV_CMD_NAV_WAYPOINT, 476551000, -1223080000, 10.0),
        (M.MAV_CMD_NAV_WAYPOINT, 476551000, -1223079000, 10.0),
    ]
    end = time.time() + 3.0
    last = 0.0
    requested = False
    while time.time() < end and res["mission_ack"] is None:
        if not requested and time.time() - last > 0.5:
            m.mav.mission_count_send(tgt[0], tgt[1], len(items), M.MAV_MISSION_TYPE_MISSION)
            last = time.time()
        msg = m.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                           blocking=True, timeout=0.1)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            res["mission_ack"] = mavutil.mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
            break
        requested = True
        cmd, lat, lon, alt = items[msg.seq]
        m.mav.mission_item_int_send(
            tgt[0], tgt[1], msg.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd,
            0, 1, 0, 0, 0, 0, lat, lon, alt, M.MAV_MISSION_TYPE_MISSION)
    s = m.mav.signing
    res["sig_count"] = s.sig_count
    res["badsig_count"] = s.badsig_count
    res["goodsig_count"] = s.goodsig_count
    res["unsigned_count"] = s.unsigned_count
    res["reject_count"] = s.reject_count
    print("RESULT " + json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
