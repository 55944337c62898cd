#!/usr/bin/env python3
"""Regenerates the README's Table I from a fresh `pddf demo` run, so that the figures in
the README are the program's, not typed by hand.

    python3 scripts/update-readme-tables.py          # runs the demo (about a minute)
    python3 scripts/update-readme-tables.py DIR      # uses DIR/results.csv of a demo run

The table is the block of lines starting with "| data set | grid | filter |" in
README.md; it is replaced in place (README.md is rewritten through a temporary file).
"""
import csv
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEADER = "| data set | grid | filter | x error | y error | total | paper |"


def results(dir_):
    with open(os.path.join(dir_, "results.csv"), newline="") as f:
        return list(csv.DictReader(f))


def table(rows):
    out = [HEADER, "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        out.append(
            "| {} | {} | {} | {:.2f} m | {:.2f} m | {:.2f} m | {:.2f} m |".format(
                r["data_set"], r["grid"], r["filter"], float(r["x_error_m"]), float(r["y_error_m"]),
                float(r["total_error_m"]), float(r["paper_total_error_m"]))
        )
    return out


def main():
    if len(sys.argv) > 1:
        rows = results(sys.argv[1])
    else:
        with tempfile.TemporaryDirectory() as d:
            subprocess.run(["cargo", "run", "--release", "--", "demo", "--out", d], cwd=ROOT, check=True)
            rows = results(d)
    path = os.path.join(ROOT, "README.md")
    lines = open(path).read().split("\n")
    start = next(i for i, l in enumerate(lines) if l.startswith(HEADER))
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    lines[start:end] = table(rows)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines))
    os.replace(tmp, path)
    print(f"README.md: Table I from {len(rows)} runs")


if __name__ == "__main__":
    main()
