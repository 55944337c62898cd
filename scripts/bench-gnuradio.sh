#!/usr/bin/env bash
# Bearings speed beside the paper's flowgraph in GNU Radio 3.10 (Debian's `gnuradio`).
# Installs gnuradio when Debian's /usr/bin/python3 cannot import it (the only Python it
# imports from), builds pddf in release, then runs scripts/bench_gnuradio.py, which
# simulates 20 MS/s ci8 recordings, times `pddf bearings` (coherent and doppler) and the
# flowgraph in alternating runs, and prints the ratios. Options pass through
# (--dwells 150,1515 --duration 8 --runs 3).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! /usr/bin/python3 -c 'import gnuradio.filter' 2>/dev/null; then
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends gnuradio
fi
cargo build --release -q -p pddf-cli
exec /usr/bin/python3 scripts/bench_gnuradio.py "$@"
