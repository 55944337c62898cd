#!/usr/bin/env bash
# Localizer speed beside the Python `particles` library on the same model and data.
# Sets up its own virtual environment (target/peer-venv, `pip install particles`), then
# runs `cargo bench -p pddf --bench filter`, which writes the observation windows, runs
# pddf's bootstrap filter and the Python one on them, and prints the ratio.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/peer-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet particles
fi
PDDF_PEER_PYTHON="$(pwd)/$venv/bin/python" cargo bench -p pddf --bench filter
