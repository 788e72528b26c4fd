#!/usr/bin/env bash
# The full fault campaign (issue 7): a real demo server and four real agents, kill -9 of the
# server or an agent at random moments, then the count (see tests/faults/campaign.rs).
#   scripts/fault-campaign.sh            # 120 faults, seed 7
#   FAULTS=300 SEED=11 scripts/fault-campaign.sh
#   ROBOTA_TEST_DB=postgres scripts/fault-campaign.sh   # the server on PostgreSQL
set -euo pipefail
cd "$(dirname "$0")/.."
export ROBOTA_FAULTS="${FAULTS:-120}" ROBOTA_FAULT_SEED="${SEED:-7}"
cargo test --release -p robota-e2e --test faults -- --nocapture --test-threads 1 campaign::
