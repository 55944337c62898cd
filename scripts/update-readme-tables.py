#!/usr/bin/env python3
"""Regenerates the README's tables of figures from fresh runs, so that the figures in the
README are the program's, not typed by hand.

    python3 scripts/update-readme-tables.py              # Table I: runs the demo (~1 min)
    python3 scripts/update-readme-tables.py DIR          # Table I from DIR/table-i.md (the demo
                                                         # writes it, rounded as it prints it)
    python3 scripts/update-readme-tables.py --evaluate   # the localizer's evaluation table:
                                                         # pddf evaluate --runs 20 --first-seed 1000 (~5 min)
    python3 scripts/update-readme-tables.py --evaluate FILE   # ... from that command's saved output

Each table is the block of lines starting with its header row in README.md; it is
replaced in place (README.md is rewritten through a temporary file).
"""
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEADER = "| data set | grid | filter | x error | y error | total | paper |"


def table_i(dir_):
    """The demo's own Table I rows (table-i.md), rounded as the demo prints them."""
    return open(os.path.join(dir_, "table-i.md")).read().rstrip("\n").split("\n")


EVAL_HEADER = "| case | filter median | p90 | RMS / CRLB | coverage | batch median | p90 | RMS / CRLB | coverage |"


def replace_block(header, new_rows):
    path = os.path.join(ROOT, "README.md")
    lines = open(path).read().split("\n")
    start = next(i for i, l in enumerate(lines) if l.startswith(header))
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    old = lines[start:end]
    lines[start:end] = new_rows(old)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines))
    os.replace(tmp, path)


def evaluation(text):
    """Rows of `pddf evaluate`'s table: case -> method -> (median, p90, ratio, coverage)."""
    out = {}
    for line in text.splitlines():
        f = line.split()
        if len(f) >= 12 and f[1] in ("filter", "batch") and f[2].isdigit():
            out.setdefault(f[0], {})[f[1]] = (f[3], f[5], f[11], f[12])
    return out


def eval_table(res):
    keys = {"circle": "circle", "line": "line", "figure-8": "figure8", "cart": "cart", "UAS": "uas",
            "pulsed": "pulsed", "moving": "moving", "far": "far"}

    def rows(old):
        out = old[:2]
        for l in old[2:]:
            label = l.split("|")[1].strip()
            case = keys[label.split()[0]]
            cells = [label]
            for m in ("filter", "batch"):
                med, p90, ratio, cov = res[case][m]
                cells += [f"{med} m", f"{p90} m", ratio, f"{cov} %"]
            out.append("| " + " | ".join(cells) + " |")
        return out

    return rows


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--evaluate":
        if len(sys.argv) > 2:
            text = open(sys.argv[2]).read()
        else:
            cmd = ["cargo", "run", "--release", "--", "evaluate", "--runs", "20", "--first-seed", "1000"]
            text = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
        replace_block(EVAL_HEADER, eval_table(evaluation(text)))
        print("README.md: the evaluation table regenerated")
        return
    if len(sys.argv) > 1:
        block = table_i(sys.argv[1])
    else:
        with tempfile.TemporaryDirectory() as d:
            subprocess.run(["cargo", "run", "--release", "--", "demo", "--out", d], cwd=ROOT, check=True)
            block = table_i(d)
    if block[0] != HEADER:
        sys.exit(f"table-i.md does not start with the header {HEADER}")
    rows = block[2:]
    path = os.path.join(ROOT, "README.md")
    lines = open(path).read().split("\n")
    start = next(i for i, l in enumerate(lines) if l.startswith(HEADER))
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    lines[start:end] = block
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines))
    os.replace(tmp, path)
    print(f"README.md: Table I from {len(rows)} runs")


if __name__ == "__main__":
    main()
