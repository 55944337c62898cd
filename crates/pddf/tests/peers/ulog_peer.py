"""The other side of pddf's ULog tests: pyulog (PX4's own reader) reads a log and says
what it holds, in files the Rust test compares with what pddf read.

    python ulog_peer.py dump LOG.ulg OUT_DIR
        OUT_DIR/attitude.csv  boot_us,q0,q1,q2,q3   (vehicle_attitude, instance 0)
        OUT_DIR/gps.csv       boot_us,time_utc_usec,lat,lon,fix_type (vehicle_gps_position)
"""
import os
import sys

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


if __name__ == "__main__":
    if sys.argv[1] == "dump":
        dump(sys.argv[2], sys.argv[3])
    else:
        sys.exit("unknown command " + sys.argv[1])
