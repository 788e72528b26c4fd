#!/usr/bin/env bash
# Full fuzzing run of the validators (issue 7): proptest at high case counts, release build.
# CI runs the same targets with 3,000 cases each.
#   scripts/fuzz.sh                 # 200,000 cases per target
#   CASES=1000000 scripts/fuzz.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PROPTEST_CASES="${CASES:-200000}" cargo test --release -p robota-e2e --test fuzz -- --nocapture --test-threads 2
