"""The other side of pddf's ULog tests: pyulog (PX4's own reader) reads a log and says
what it holds, in files the Rust test compares with what pddf read.

    python ulog_peer.py dump LOG.ulg OUT_DIR
        OUT_DIR/attitude.csv  boot_us,q0,q1,q2,q3   (vehicle_attitude, instance 0)
        OUT_DIR/gps.csv       boot_us,time_utc_usec,lat,lon,fix_type (vehicle_gps_position)
    python ulog_peer.py write FLIGHT.csv TEMPLATE.ulg OUT.ulg
        a ULog of a simulated flight (the message CSV of mavlink_peer.py: pos and att
        lines), written by pyulog's ULog.write_ulog with the real log's own PX4 message
        formats: vehicle_gps_position (lat/lon 1e-7 degrees, alt mm, time_utc_usec, a 3D
        fix) and vehicle_attitude (q from roll, pitch, yaw, computed here)
"""
import math
import os
import sys

import numpy as np

from pyulog import ULog


def dump(log, out):
    u = ULog(log)
    os.makedirs(out, exist_ok=True)
    att = u.get_dataset("vehicle_attitude", 0).data
    with open(os.path.join(out, "attitude.csv"), "w") as f:
        f.write("boot_us,q0,q1,q2,q3\n")
        ts = att.get("timestamp_sample", att["timestamp"])
        for i in range(len(ts)):
            q = [repr(float(att["q[%d]" % k][i])) for k in range(4)]
            f.write("%d,%s\n" % (int(ts[i]), ",".join(q)))
    g = u.get_dataset("vehicle_gps_position", 0).data
    with open(os.path.join(out, "gps.csv"), "w") as f:
        f.write("boot_us,time_utc_usec,lat,lon,fix_type\n")
        for i in range(len(g["timestamp"])):
            f.write("%d,%d,%d,%d,%d\n" % (int(g["timestamp"][i]), int(g["time_utc_usec"][i]),
                                          int(g["lat"][i]), int(g["lon"][i]), int(g["fix_type"][i])))


def quat(roll, pitch, yaw):
    """Body to NED, scalar first (z-y-x Euler angles), as PX4's vehicle_attitude.q."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def write(flight, template, out):
    u = ULog(template)
    keep = [d for d in u.data_list if d.name in ("vehicle_attitude", "vehicle_gps_position") and d.multi_id == 0]
    pos, att = [], []
    for line in open(flight):
        f = line.strip().split(",")
        if f[0] == "pos":
            pos.append((int(f[2]) * 1000, int(f[1]), int(f[3]), int(f[4]), int(f[5])))
        elif f[0] == "att":
            att.append((int(f[2]) * 1000, quat(float(f[3]), float(f[4]), float(f[5]))))
    for d in keep:
        rows = pos if d.name == "vehicle_gps_position" else att
        n = len(rows)
        d.data = {k: np.resize(v, n) for k, v in d.data.items()}
        d.data["timestamp"] = np.array([r[0] for r in rows], dtype=np.uint64)
        if d.name == "vehicle_gps_position":
            d.data["time_utc_usec"] = np.array([r[1] for r in rows], dtype=np.uint64)
            d.data["lat"] = np.array([r[2] for r in rows], dtype=np.int32)
            d.data["lon"] = np.array([r[3] for r in rows], dtype=np.int32)
            d.data["alt"] = np.array([r[4] for r in rows], dtype=np.int32)
            d.data["fix_type"] = np.full(n, 3, dtype=np.uint8)
            d.data["eph"] = np.full(n, 1.0, dtype=np.float32)
        else:
            for k in range(4):
                d.data["q[%d]" % k] = np.array([r[1][k] for r in rows], dtype=np.float32)
    u._data_list = keep
    u.write_ulog(out)


if __name__ == "__main__":
    if sys.argv[1] == "dump":
        dump(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "write":
        write(sys.argv[2], sys.argv[3], sys.argv[4])
    else:
        sys.exit("unknown command " + sys.argv[1])
