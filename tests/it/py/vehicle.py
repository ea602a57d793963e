#!/usr/bin/env python3
"""A minimal pymavlink *vehicle* for scanplan's link tests (tests/it/mavlink.rs).

Usage: vehicle.py SCENARIO
  ok      accept an upload, requesting items with the legacy MISSION_REQUEST, then serve
          the download with MISSION_ITEM_INT
  deny    answer MISSION_ACK DENIED after item 2 of the upload
  golden  print reference frames (hex) built by pymavlink and exit

Binds udpin:127.0.0.1:0 and prints `PORT n`; at the end prints `RESULT {json}`.
Every wait is bounded (20 s overall).
"""
import json
import os
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as M  # noqa: E402


def golden():
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.seq = 7
    frames = {}
    m = M.MAVLink_set_position_target_local_ned_message(
        123456, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0000,
        1.5, -2.25, -10.0, 0.5, 0.25, -0.125, 0.0625, -0.5, 1.0, 0.75, -0.375)
    frames["set_position_target_local_ned"] = m.pack(mav).hex()
    mav.seq = 7
    m = M.MAVLink_mission_item_int_message(
        1, 1, 3, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0.0, 1.0, 0.0, 270.0, 476573000, -1223076000, 10.5, M.MAV_MISSION_TYPE_MISSION)
    frames["mission_item_int"] = m.pack(mav).hex()
    mav.seq = 7
    m = M.MAVLink_command_long_message(
        1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    frames["command_long"] = m.pack(mav).hex()
    print("RESULT " + json.dumps(frames))


def vehicle(scenario):
    m = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1,
                                   dialect="common")
    print("PORT %d" % m.port.getsockname()[1], flush=True)
    stored = []
    uploaded = None
    legacy_requests = 0
    end = time.time() + 20
    last_hb = 0
    upload = None  # (count, items, next_seq, last_req_time, retries)
    result = {"acks_received": []}
    done = False
    while time.time() < end and not done:
        now = time.time()
        if now - last_hb > 0.5:
            try:
                m.mav.heartbeat_send(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                     M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5, M.MAV_STATE_STANDBY)
            except Exception:
                pass
            last_hb = now
        if upload is not None and now - upload[3] > 1.5:
            if upload[4] >= 5:
                m.mav.mission_ack_send(255, 190, M.MAV_MISSION_OPERATION_CANCELLED, upload[5])
                upload = None
            else:
                m.mav.mission_request_send(255, 190, upload[2], upload[5])
                upload[3] = now
                upload[4] += 1
        msg = m.recv_match(blocking=True, timeout=0.05)
        if msg is None:
            continue
        t = msg.get_type()
        if t == "COMMAND_LONG" and msg.command == M.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 148:
            m.mav.command_ack_send(M.MAV_CMD_REQUEST_MESSAGE, M.MAV_RESULT_ACCEPTED)
            caps = M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            m.mav.autopilot_version_send(caps, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 1)
        elif t == "MISSION_COUNT":
            upload = [msg.count, [], 0, time.time(), 0, msg.mission_type]
            m.mav.mission_request_send(255, 190, 0, msg.mission_type)  # legacy request
            legacy_requests += 1
        elif t == "MISSION_ITEM_INT" and upload is not None:
            if msg.seq != upload[2]:
                m.mav.mission_request_send(255, 190, upload[2], upload[5])
                continue
            upload[1].append(msg)
            upload[2] += 1
            upload[3] = time.time()
            upload[4] = 0
            if scenario == "deny" and upload[2] == 3:
                m.mav.mission_ack_send(255, 190, M.MAV_MISSION_DENIED, upload[5])
                upload = None
                result["denied_after"] = 3
                done = True
                continue
            if upload[2] == upload[0]:
                stored = upload[1]
                uploaded = len(stored)
                m.mav.mission_ack_send(255, 190, M.MAV_MISSION_ACCEPTED, upload[5])
                upload = None
            else:
                m.mav.mission_request_send(255, 190, upload[2], upload[5])
                legacy_requests += 1
        elif t == "MISSION_REQUEST_LIST":
            m.mav.mission_count_send(255, 190, len(stored), msg.mission_type)
        elif t == "MISSION_REQUEST_INT":
            if msg.seq < len(stored):
                s = stored[msg.seq]
                m.mav.mission_item_int_send(255, 190, s.seq, s.frame, s.command, s.current,
                                            s.autocontinue, s.param1, s.param2, s.param3, s.param4,
                                            s.x, s.y, s.z, s.mission_type)
            else:
                m.mav.mission_ack_send(255, 190, M.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
        elif t == "MISSION_ACK":
            result["acks_received"].append(msg.type)
            if scenario == "ok" and uploaded is not None and msg.type == M.MAV_MISSION_ACCEPTED:
                done = True  # the GCS finished its download
    result["uploaded"] = uploaded
    result["legacy_requests"] = legacy_requests
    result["items"] = [
        {"seq": s.seq, "command": s.command, "frame": s.frame, "x": s.x, "y": s.y, "z": s.z,
         "params": [None if p != p else p for p in (s.param1, s.param2, s.param3, s.param4)]}
        for s in stored
    ]
    print("RESULT " + json.dumps(result), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "golden":
        golden()
    else:
        vehicle(sys.argv[1])
