#!/usr/bin/env bash
# The tests: what they need installed (scripts/install-test-tools.sh), then every test
# of the workspace in release mode. `.ci/run` runs exactly this, after fmt and clippy.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-test-tools.sh
# The browser test fails, rather than skips, when the browser is missing here.
export PDDF_REQUIRE_BROWSER=1
cargo test --workspace --release
