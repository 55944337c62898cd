#!/usr/bin/python3
"""Times `pddf bearings` (coherent, the default, and doppler) against the paper's GNU Radio
flowgraph (scripts/gr_paper_flowgraph.py) on the same 20 MS/s ci8 recordings, in
alternating runs, and prints throughput and the ratios. Standard library only; run by
scripts/bench-gnuradio.sh, which installs GNU Radio and builds pddf first.

Each program reads the same file (from the page cache after the first run). Wall time
is the whole `pddf` process against GNU Radio's `top_block.run()` alone (its Python start-up
and flowgraph set-up are not counted); CPU time is user + system of each whole process, so
the CPU ratio is the per-core one (GNU Radio runs a thread per block and uses both cores).
"""

import argparse
import array
import cmath
import json
import math
import os
import resource
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PDDF = os.path.join(ROOT, "target", "release", "pddf")
FLOWGRAPH = os.path.join(ROOT, "scripts", "gr_paper_flowgraph.py")


def run_timed(cmd):
    """(wall seconds, cpu seconds, stdout) of a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit(f"bench: {' '.join(cmd)} failed ({p.returncode}):\n{p.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, p.stdout


def circular_spread_deg(angles_rad):
    """Circular standard deviation (degrees) of angles about their circular mean."""
    z = sum(cmath.exp(1j * a) for a in angles_rad) / len(angles_rad)
    r = min(abs(z), 1.0)
    return math.degrees(math.sqrt(-2.0 * math.log(r))) if r > 0 else float("inf")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dwells", default="150,500,1515,15150", help="samples per antenna, comma-separated")
    p.add_argument("--duration", type=float, default=8.0, help="recording length, seconds")
    p.add_argument("--runs", type=int, default=3, help="alternating runs of each program")
    p.add_argument("--dir", default=os.path.join(ROOT, "target", "bench-gnuradio"))
    a = p.parse_args()
    os.makedirs(a.dir, exist_ok=True)
    fs, antennas, offset = 20e6, 4, 100e3
    rows = []
    for dwell in [int(d) for d in a.dwells.split(",")]:
        base = os.path.join(a.dir, f"rec-{dwell}")
        subprocess.run([PDDF, "simulate", "recording", "--out", base, "--sample-rate", str(fs),
                        "--center-freq", "150e6", "--tag-freq", str(150e6 + offset), "--antennas", str(antennas),
                        "--dwell", str(dwell), "--duration", str(a.duration), "--snr", "40", "--datatype", "ci8",
                        "--schedule", "fixed", "--bearing", "60", "--seed", "1"],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        data = base + ".sigmf-data"
        samples = os.path.getsize(data) // 2
        gr_out = base + ".gr.f32"
        best = {"gnuradio": (math.inf, math.inf), "coherent": (math.inf, math.inf), "doppler": (math.inf, math.inf)}
        info = {}
        for _ in range(a.runs):
            for name in ["gnuradio", "coherent", "doppler"]:
                if name == "gnuradio":
                    wall, cpu, out = run_timed(["/usr/bin/python3", FLOWGRAPH, data, "--sample-rate", str(fs),
                                                "--antennas", str(antennas), "--dwell", str(dwell),
                                                "--offset", str(offset), "--out", gr_out])
                    info = json.loads(out.strip().splitlines()[-1])
                    wall = info["seconds"]
                else:
                    wall, cpu, _ = run_timed([PDDF, "bearings", base + ".sigmf-meta", "--method", name,
                                              "-o", f"{base}.{name}.csv"])
                w, c = best[name]
                best[name] = (min(w, wall), min(c, cpu))
        with open(gr_out, "rb") as f:
            gr = array.array("f", f.read())
        gr = [x for x in gr[len(gr) // 10:] if math.isfinite(x)]
        spread = circular_spread_deg(gr) if gr else float("nan")
        gw, gc = best["gnuradio"]
        for name in ["coherent", "doppler"]:
            w, c = best[name]
            rows.append((dwell, name, samples / w / 1e6, samples / gw / 1e6, gw / w, gc / c))
        print(f"N={dwell}: GNU Radio {info['taps']} taps, decimation {info['decimation']}, "
              f"{info['bearings']} bearings, spread {spread:.2f} deg about their mean", flush=True)
    print()
    print("| dwell N | f_r | pddf method | pddf MS/s | GNU Radio MS/s | wall ratio | CPU ratio |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for dwell, name, ms, gms, wr, cr in rows:
        print(f"| {dwell} | {fs / (antennas * dwell):.0f} Hz | {name} | {ms:.0f} | {gms:.0f} | {wr:.1f}x | {cr:.1f}x |")


if __name__ == "__main__":
    main()
