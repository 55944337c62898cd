"""The other side of pddf's MAVLink tests: pymavlink writes a telemetry log (.tlog) of a
flight, or plays the flight as a vehicle over UDP and listens, as a ground station would,
for what pddf sends back.

The flight is a CSV of the messages, one a line, in time order (made by the Rust test):
    pos,UNIX_US,BOOT_MS,LAT_E7,LON_E7,ALT_MM,REL_ALT_MM,HDG_CDEG   GLOBAL_POSITION_INT
    att,UNIX_US,BOOT_MS,ROLL,PITCH,YAW                             ATTITUDE (radians)
    sys,UNIX_US,BOOT_MS                                            SYSTEM_TIME
    home,UNIX_US,BOOT_MS,LAT_E7,LON_E7,ALT_MM                      HOME_POSITION

    python mavlink_peer.py tlog FLIGHT.csv OUT.tlog
        each message after its 8-byte big-endian UNIX time (µs), as a ground station
        records it (20 ms after it was sent)
    python mavlink_peer.py play FLIGHT.csv udpout:HOST:PORT SPEED LINGER_S OUT.json
        sends the messages at SPEED times their pace, then listens LINGER_S more, writing
        what came back to OUT.json every 0.2 s: ADSB_VEHICLE, STATUSTEXT, COMMAND_LONG,
        SET_POSITION_TARGET_GLOBAL_INT and HEARTBEAT messages
"""
import json
import os
import struct
import sys
import time

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2


def messages(path, mav):
    for line in open(path):
        f = line.strip().split(",")
        kind, unix_us, boot = f[0], int(f[1]), int(f[2])
        if kind == "pos":
            m = mav.global_position_int_encode(boot, int(f[3]), int(f[4]), int(f[5]), int(f[6]), 0, 0, 0, int(f[7]))
        elif kind == "att":
            m = mav.attitude_encode(boot, float(f[3]), float(f[4]), float(f[5]), 0.0, 0.0, 0.0)
        elif kind == "sys":
            m = mav.system_time_encode(unix_us, boot)
        elif kind == "home":
            m = mav.home_position_encode(int(f[3]), int(f[4]), int(f[5]), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
        else:
            continue
        yield unix_us, m


def tlog(inp, out):
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    with open(out, "wb") as f:
        for unix_us, m in messages(inp, mav):
            f.write(struct.pack(">Q", unix_us + 20000) + m.pack(mav))


def play(inp, addr, speed, linger, out):
    conn = mavutil.mavlink_connection(addr, source_system=1, source_component=1, dialect="common")
    got = {"ADSB_VEHICLE": [], "STATUSTEXT": [], "COMMAND_LONG": [], "HEARTBEAT": 0,
           "SET_POSITION_TARGET_GLOBAL_INT": []}

    def listen():
        while True:
            m = conn.recv_match(blocking=False)
            if m is None:
                return
            t = m.get_type()
            if t == "ADSB_VEHICLE":
                got[t].append({"lat": m.lat, "lon": m.lon, "callsign": m.callsign, "ICAO_address": m.ICAO_address})
            elif t == "STATUSTEXT":
                got[t].append(m.text)
            elif t == "COMMAND_LONG":
                got[t].append({"command": m.command, "param1": m.param1, "param2": m.param2})
            elif t == "SET_POSITION_TARGET_GLOBAL_INT":
                got[t].append({"lat_int": m.lat_int, "lon_int": m.lon_int, "alt": m.alt,
                               "frame": m.coordinate_frame, "type_mask": m.type_mask,
                               "target_system": m.target_system, "target_component": m.target_component})
            elif t == "HEARTBEAT":
                got[t] += 1
            elif t == "TIMESYNC" and m.tc1 == 0:
                # Answer as an autopilot does: tc1 is this side's clock, in ns.
                conn.mav.timesync_send(int(time.monotonic() * 1e9), m.ts1)

    msgs = list(messages(inp, conn.mav))
    t0, wall0 = msgs[0][0], time.monotonic()
    for unix_us, m in msgs:
        due = wall0 + (unix_us - t0) * 1e-6 / speed
        while time.monotonic() < due:
            listen()
            time.sleep(min(0.002, max(0.0, due - time.monotonic())))
        conn.mav.send(m)
    # Then listen on, writing what came so far every 0.2 s (the test reads it when pddf
    # has ended, and stops this side).
    end = time.monotonic() + linger
    while time.monotonic() < end:
        listen()
        json.dump(got, open(out + ".tmp", "w"))
        os.replace(out + ".tmp", out)
        time.sleep(0.2)


if __name__ == "__main__":
    if sys.argv[1] == "tlog":
        tlog(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "play":
        play(sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]), sys.argv[6])
    else:
        sys.exit("unknown command " + sys.argv[1])
