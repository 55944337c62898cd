#!/usr/bin/env bash
# Installs what the tests need beyond the Rust toolchain: Debian's Chromium, for the
# browser test of `pddf serve`'s page (crates/pddf-cli/tests/serve.rs). Run by
# scripts/test.sh (the README's test command), so CI always has it. Does nothing when
# a browser is already there; says so, and goes on, where it cannot install one.
set -uo pipefail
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
