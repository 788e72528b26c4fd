#!/usr/bin/env bash
# Load (issue 7): N simulated robots polling plans (If-None-Match) and uploading sessions against
# the release server on 127.0.0.1; prints errors, p50/p99 per request kind, server RSS and CPU,
# sessions per second. Arguments go to the harness (tests/load/main.rs):
#   scripts/load.sh                                   # 2,000 robots, 10 minutes
#   scripts/load.sh --robots 200 --secs 20            # smoke
#   scripts/load.sh --out load.json --workers 1
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p server --bin server -p robota-e2e --bin load
target_dir="${CARGO_TARGET_DIR:-target}"
# Thousands of robots: keep-alive connections need file descriptors on both sides.
ulimit -n 65536 2>/dev/null || ulimit -n "$(ulimit -Hn)"
exec "$target_dir/release/load" "$@"
