#!/usr/bin/env bash
# Installs what the tests need beyond the Rust toolchain. Run by scripts/test.sh (the
# README's test command), so CI always has them:
# - Debian's Chromium, for the browser test of `pddf serve`'s page
#   (crates/pddf-cli/tests/serve.rs);
# - a Python virtual environment, target/test-venv, with the flight-log peers pyulog and
#   pymavlink (PyPI), which read and write the logs pddf reads (crates/pddf/tests/
#   flight_logs.rs); the tests find it there, or at $PDDF_PEER_PYTHON.
# Does nothing for what is already there; says so, and goes on, where it cannot install.
set -uo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
if ! "$venv/bin/python" -c "import pyulog, pymavlink" >/dev/null 2>&1; then
  if ! python3 -m venv "$venv" >/dev/null 2>&1; then
    echo "install-test-tools: python3 -m venv failed; the flight-log peer tests will say so" >&2
  elif ! "$venv/bin/pip" install --quiet --disable-pip-version-check "pyulog==1.3.0" "pymavlink==2.4.50"; then
    echo "install-test-tools: pip could not install pyulog and pymavlink; the peer tests will say so" >&2
  fi
fi
for b in chromium chromium-browser; do
  if command -v "$b" >/dev/null 2>&1; then exit 0; fi
done
if [ "$(id -u)" = 0 ]; then SUDO=(); elif command -v sudo >/dev/null 2>&1; then SUDO=(sudo -n); else
  echo "install-test-tools: not root and no sudo: chromium not installed; the browser test will say so" >&2
  exit 0
fi
export DEBIAN_FRONTEND=noninteractive
if ! { "${SUDO[@]}" apt-get update -qq && "${SUDO[@]}" apt-get install -y -qq chromium >/dev/null; }; then
  echo "install-test-tools: apt-get could not install chromium; the browser test will say so" >&2
fi
exit 0
