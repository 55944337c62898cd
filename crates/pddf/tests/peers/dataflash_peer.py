"""The other side of pddf's DataFlash test: writes an ArduPilot DataFlash log (.bin) of a
flight as ArduPilot lays it out (FMT messages, then GPS, ATT and ORGN), and reads it back
with pymavlink's DFReader, ArduPilot's own Python reader, to show it is one.

The flight is the message CSV of mavlink_peer.py (pos, att, sys, home lines).

    python dataflash_peer.py write FLIGHT.csv OUT.bin
    python dataflash_peer.py check LOG.bin      prints {"GPS": n, "ATT": n, "ORGN": n}
"""
import json
import struct
import sys

GPS_EPOCH_US = 315964800 * 1000000
LEAP_S = 18
FMTS = [
    # type, name, format, labels
    (128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"),
    (130, "GPS", "QBBIHBcLLeffff", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw"),
    (131, "ATT", "QccccCCCCB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF"),
    (132, "ORGN", "QBLLe", "TimeUS,Type,Lat,Lng,Alt"),
]
SIZES = {"B": "B", "b": "b", "H": "H", "h": "h", "I": "I", "i": "i", "Q": "Q", "q": "q", "f": "f",
         "c": "h", "C": "H", "e": "i", "E": "I", "L": "i", "n": "4s", "N": "16s", "Z": "64s"}


def packer(fmt):
    return struct.Struct("<" + "".join(SIZES[c] for c in fmt))


def write(inp, out):
    structs = {t: packer(f) for t, _, f, _ in FMTS}
    with open(out, "wb") as o:
        def msg(t, *vals):
            o.write(bytes([0xA3, 0x95, t]) + structs[t].pack(*vals))
        for t, name, f, labels in FMTS:
            msg(128, t, 3 + structs[t].size, name.encode(), f.encode(), labels.encode())
        for line in open(inp):
            f = line.strip().split(",")
            kind, unix_us, boot_us = f[0], int(f[1]), int(f[2]) * 1000
            if kind == "pos":
                gps_us = unix_us - GPS_EPOCH_US + LEAP_S * 1000000
                wk, gms = divmod(gps_us // 1000, 604800000)
                msg(130, boot_us, 0, 3, gms, wk, 12, 80, int(f[3]), int(f[4]), int(f[5]) // 10, 12.0, 0.0, 0.0, 0.0)
            elif kind == "att":
                r, p, y = (float(v) * 18000.0 / 3.141592653589793 for v in f[3:6])
                msg(131, boot_us, 0, round(r), 0, round(p), 0, round(y) % 36000, 0, 0, 3)
            elif kind == "home":
                msg(132, boot_us, 1, int(f[3]), int(f[4]), int(f[5]) // 10)


def check(log):
    from pymavlink import DFReader
    r = DFReader.DFReader_binary(log)
    n = {}
    while True:
        m = r.recv_msg()
        if m is None:
            break
        n[m.get_type()] = n.get(m.get_type(), 0) + 1
    print(json.dumps(n))


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "check":
        check(sys.argv[2])
    else:
        sys.exit("unknown command " + sys.argv[1])
