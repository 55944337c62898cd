#!/usr/bin/env bash
# The tests: what they need installed (scripts/install-test-tools.sh), then every test
# of the workspace in release mode. `.ci/run` runs exactly this, after fmt and clippy.
# Every test binary runs even when one fails (--no-fail-fast); the script then fails.
# No test depends on wall-clock timing (they wait for conditions, with generous limits),
# so the suite passes on a busy machine; timing figures are benchmarks (cargo bench).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-test-tools.sh
# The browser test fails, rather than skips, when the browser is missing here.
export PDDF_REQUIRE_BROWSER=1
# The flight-log tests fail, rather than skip, when pyulog or pymavlink is missing.
export PDDF_REQUIRE_PEERS=1
cargo test --workspace --release --no-fail-fast
