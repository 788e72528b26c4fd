#!/usr/bin/env bash
# Plan polls against a bare route (issue 14): the release server with demo data (its own
# temporary database, a free port on 127.0.0.1, inference drained first so nothing else runs)
# and `server/examples/bare_plan.rs` serving the same plan bytes and ETag. wrk (1 thread,
# 32 connections, BENCH_SECS seconds each, default 10) polls the plan with `If-None-Match`
# (304) and without (200) on both, then on the server the plan as a BehaviorTree.CPP tree
# (`Accept: application/xml`, 304 and 200: the bare route serves no tree), `/healthz` and
# `/robot/me`; prints
# req/s, p50 and p99 of each, wrk's own lines, and the server/bare ratio of the same run. It also
# prints the CPU time the answering process spent per request (all its threads, from
# /proc/PID/stat) and the ratio of those: on a busy machine (a build next door)
# req/s say more about the neighbour than about the server, CPU per request much less so.
#   scripts/bench-plan.sh
#   BENCH_SECS=3 scripts/bench-plan.sh        # smoke
#   BENCH_BIN_DIR=/tmp/before scripts/bench-plan.sh   # binaries built elsewhere (no build)
# Needs wrk, jq and curl (apt-get install -y wrk jq curl).
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${BENCH_SECS:-10}"
# shellcheck source=scripts/lib/bench.sh
. scripts/lib/bench.sh
need_tools bench-plan wrk jq curl
# BENCH_BIN_DIR: binaries built already (a directory holding `server` and `examples/bare_plan`).
if [ -n "${BENCH_BIN_DIR:-}" ]; then
    bin="$BENCH_BIN_DIR"
else
    cargo build --release -q -p server --bin server --example bare_plan
    bin="${CARGO_TARGET_DIR:-target}/release"
fi
tmp="$(mktemp -d)"
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
    rm -rf "$tmp"
}
trap cleanup EXIT

# The server with demo data on its own SQLite file; the demo's jobs drain first.
start_demo server "$tmp/data/robota.db"
server_pid="$demo_pid"
base="$demo_base"
robot="$token"
patient="$(jq -r '.robots[0].patient_id' "$creds")"

# The plan once: its bytes and ETag, for the bare route.
curl -fsS -D "$tmp/plan.headers" -o "$tmp/plan.json" -H "Authorization: Bearer $robot" "$base/api/v1/robot/plan"
etag="$(sed -n 's/^[Ee][Tt][Aa][Gg]: *//p' "$tmp/plan.headers" | tr -d '\r')"
[ -n "$etag" ] || { echo "bench-plan: the plan has no ETag" >&2; exit 1; }
bare_port="$(( (RANDOM % 20000) + 30000 ))"
while ss -ltn | grep -q ":$bare_port "; do bare_port=$((bare_port + 1)); done
"$bin/examples/bare_plan" "127.0.0.1:$bare_port" "$tmp/plan.json" "$etag" &
pids+=("$!")
bare_pid="$!"
bare="http://127.0.0.1:$bare_port"
for _ in $(seq 100); do curl -fsS -o /dev/null "$bare/api/v1/robot/plan" 2>/dev/null && break; sleep 0.1; done
echo "plan: $(wc -c <"$tmp/plan.json") bytes, ETag $etag; server $base, bare $bare; wrk -t1 -c32 -d${secs}s"

# One wrk run against the process $1: prints its lines and leaves "req/s p50 p99 cpu-µs/req" in
# $result.
run() {
    local pid="$1" name="$2" url="$3"
    shift 3
    local out before after rps p50 p99 cpu codes
    before="$(cpu_ns "$pid")"
    out="$(wrk -t1 -c32 -d"${secs}s" --latency "$@" "$url")"
    after="$(cpu_ns "$pid")"
    read -r rps p50 p99 cpu _ <<<"$(wrk_digest "$out" $((after - before)))"
    codes="$(awk '/Non-2xx or 3xx responses/ {print "  non-2xx/3xx: " $NF}' <<<"$out")"
    echo "== $name"
    wrk_lines "$out"
    printf '   -> %s req/s, p50 %s, p99 %s, %s µs CPU per request%s\n' "$rps" "$p50" "$p99" "$cpu" "$codes"
    result="$rps $p50 $p99 $cpu"
}
auth=(-H "Authorization: Bearer $robot")
inm=(-H "If-None-Match: $etag")
run "$bare_pid" "bare 304" "$bare/api/v1/robot/plan" "${inm[@]}"; bare304="$result"
run "$server_pid" "server 304" "$base/api/v1/robot/plan" "${auth[@]}" "${inm[@]}"; server304="$result"
run "$bare_pid" "bare 200" "$bare/api/v1/robot/plan"; bare200="$result"
run "$server_pid" "server 200" "$base/api/v1/robot/plan" "${auth[@]}"; server200="$result"
xml=(-H "Accept: application/xml")
curl -fsS -D "$tmp/tree.headers" -o /dev/null "${auth[@]}" "${xml[@]}" "$base/api/v1/robot/plan"
tree_etag="$(sed -n 's/^[Ee][Tt][Aa][Gg]: *//p' "$tmp/tree.headers" | tr -d '\r')"
run "$server_pid" "server XML 304" "$base/api/v1/robot/plan" "${auth[@]}" "${xml[@]}" -H "If-None-Match: $tree_etag"; xml304="$result"
run "$server_pid" "server XML 200" "$base/api/v1/robot/plan" "${auth[@]}" "${xml[@]}"; xml200="$result"
run "$server_pid" "server /healthz" "$base/healthz"; healthz="$result"
run "$server_pid" "server /robot/me" "$base/api/v1/robot/me" "${auth[@]}"; me="$result"

# server/bare of req/s, and bare/server of CPU per request (both: higher is better).
ratio() {
    awk -v s="$1" -v b="$2" 'BEGIN { split(s, x, " "); split(b, y, " ");
        printf "%.1f %% (CPU %.1f %%)", 100 * x[1] / y[1], 100 * y[4] / x[4] }'
}
echo
printf '%-18s %12s %10s %10s %12s %s\n' "measure" "req/s" "p50" "p99" "CPU µs/req" "server/bare"
row() { read -r r p5 p9 c <<<"$2"; printf '%-18s %12s %10s %10s %12s %s\n' "$1" "$r" "$p5" "$p9" "$c" "${3:-}"; }
row "plan 304 bare" "$bare304"
row "plan 304 server" "$server304" "$(ratio "$server304" "$bare304")"
row "plan 200 bare" "$bare200"
row "plan 200 server" "$server200" "$(ratio "$server200" "$bare200")"
row "plan XML 304" "$xml304"
row "plan XML 200" "$xml200"
row "/healthz" "$healthz"
row "/robot/me" "$me"
echo "server log: $(wc -l <"$tmp/server.log") lines ($(du -h "$tmp/server.log" | cut -f1)) for patient $patient"
