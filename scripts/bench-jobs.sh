#!/usr/bin/env bash
# Inference-job throughput (issue 14): N simulated patients × 40 sessions over the six advice sets
# (~520 choices each, a month of twice-daily sessions) uploaded to the release server started with
# `--workers 0`; then the server restarted with its workers: time to drain the first jobs; then one
# more session each (again queued only) and a restart: time to drain the nightly jobs. Prints
# patients per minute for both and the server's peak RSS. The harness is tests/jobs/main.rs.
#   scripts/bench-jobs.sh        # N = 24
#   scripts/bench-jobs.sh 100
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p server --bin server -p robota-e2e --bin bench-jobs
target_dir="${CARGO_TARGET_DIR:-target}"
exec "$target_dir/release/bench-jobs" "${1:-24}" "$target_dir/release/server"
