#!/usr/bin/env bash
# Replicas (issue 15): plan polls with `If-None-Match` (304) against the release server with demo
# data, with wrk (BENCH_SECS seconds each, default 10, 32 connections in all):
#
#   1. SQLite, the server alone on its file (its caches need no database read);
#   2. SQLite, an API-only server (`--workers 0`) beside it on the same file: its caches check the
#      database's change counters on every poll (the cross-replica plan check);
#   3. PostgreSQL, one replica;
#   4. PostgreSQL, two replicas at once (16 connections each), their sum;
#
# and, with one connection (one request at a time, so the latency is the request's own), the two
# SQLite servers and one PostgreSQL replica: the difference of the first two is the latency of the
# cross-replica plan check.
#
# Each row gives req/s, p50, p99 and the CPU time per request of the servers and, on PostgreSQL,
# of the cluster's processes. The PostgreSQL cluster is this script's own (initdb into a temporary
# directory, a free port, as user `postgres` when run as root, fsync on as a clinic would run it;
# stopped at the end). Then uploads per second: `load` (tests/load) with 200 robots uploading
# every other poll for BENCH_SECS × 2 s on SQLite, PostgreSQL with one replica and with two.
#   scripts/bench-replicas.sh
#   BENCH_SECS=3 scripts/bench-replicas.sh     # smoke
# Needs wrk, jq, curl and Debian's postgresql (apt-get install -y wrk jq curl postgresql).
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${BENCH_SECS:-10}"
# shellcheck source=scripts/lib/bench.sh
. scripts/lib/bench.sh
need_tools bench-replicas wrk jq curl
pgbin="$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)"
[ -x "$pgbin/initdb" ] || { echo "bench-replicas: PostgreSQL is missing (apt-get install -y postgresql)" >&2; exit 1; }
cargo build --release -q -p server --bin server -p robota-e2e --bin load
bin="${CARGO_TARGET_DIR:-target}/release"
tmp="$(mktemp -d)"
chmod 755 "$tmp"
pids=()
as=()
[ "$(id -u)" -eq 0 ] && as=(runuser -u postgres --)
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
    [ -d "$tmp/pg/data" ] && "${as[@]}" "$pgbin/pg_ctl" -D "$tmp/pg/data" -m immediate stop >/dev/null 2>&1 || true
    rm -rf "$tmp"
}
trap cleanup EXIT

# The cluster: trust authentication on 127.0.0.1 only, C collation (as the README asks).
mkdir -p "$tmp/pg"
[ "$(id -u)" -eq 0 ] && chown postgres "$tmp/pg"
"${as[@]}" "$pgbin/initdb" -D "$tmp/pg/data" -U robota --auth=trust -E UTF8 --locale=C >/dev/null
pgport="$(( (RANDOM % 20000) + 30000 ))"
while ss -ltn | grep -q ":$pgport "; do pgport=$((pgport + 1)); done
"${as[@]}" "$pgbin/pg_ctl" -D "$tmp/pg/data" -l "$tmp/pg/log" -w \
    -o "-p $pgport -k $tmp/pg -c listen_addresses=127.0.0.1 -c max_connections=200" start >/dev/null
"$pgbin/createdb" -h 127.0.0.1 -p "$pgport" -U robota robota
pg_url="postgres://robota@127.0.0.1:$pgport/robota"
pg_pids() { pgrep -d ' ' -f "^postgres|$pgbin/postgres" || true; }

# wrk_on NAME "PIDS" URL…: one wrk per URL at once (32 connections split between them), each
# with the robot's token and ETag; prints the lines and a row of the summed req/s, the first
# run's p50/p99 and the CPU µs per request of PIDS (and of the cluster on PostgreSQL).
wrk_on() {
    local name="$1" procs="$2" token="$3" etag="$4"
    shift 4
    local conns=$((${CONNS:-32} / $#)) url i running=() before pg_before after pg_after
    before="$(cpu_ns_sum $procs)"
    pg_before="$(cpu_ns_sum $(pg_pids))"
    i=0
    for url in "$@"; do
        wrk -t1 -c"$conns" -d"${secs}s" --latency -H "Authorization: Bearer $token" \
            -H "If-None-Match: $etag" "$url/api/v1/robot/plan" >"$tmp/wrk.$i" &
        running+=("$!")
        i=$((i + 1))
    done
    wait "${running[@]}"
    after="$(cpu_ns_sum $procs)"
    pg_after="$(cpu_ns_sum $(pg_pids))"
    local rps=0 n=0 first="" d
    echo "== $name"
    for ((i = 0; i < $#; i++)); do
        wrk_lines "$(cat "$tmp/wrk.$i")"
        d="$(wrk_digest "$(cat "$tmp/wrk.$i")" 0)"
        read -r r _ _ _ k <<<"$d"
        rps="$(awk -v a="$rps" -v b="$r" 'BEGIN { printf "%.0f", a + b }')"
        n=$((n + k))
        [ -n "$first" ] || first="$d"
    done
    read -r _ p50 p99 _ _ <<<"$first"
    local cpu pg=""
    cpu="$(awk -v c=$((after - before)) -v n="$n" 'BEGIN { printf "%.1f", c / 1000 / n }')"
    [ "$pg_before" = 0 ] || pg="$(awk -v c=$((pg_after - pg_before)) -v n="$n" 'BEGIN { printf "%.1f", c / 1000 / n }')"
    rows+=("$(printf '%-40s %10s %9s %9s %14s %14s' "$name" "$rps" "$p50" "$p99" "$cpu" "${pg:--}")")
}
rows=()

# SQLite: the demo server, then an API-only server beside it on the same file.
start_demo sqlite "$tmp/sqlite/robota.db"
sqlite_pid="$demo_pid"
sqlite_base="$demo_base"
wrk_on "SQLite, one server" "$sqlite_pid" "$token" "$etag" "$sqlite_base"
start_server sqlite-api "$bin/server" --workers 0 --db "$tmp/sqlite/robota.db"
wrk_on "SQLite, API-only (checks the counters)" "$started_pid" "$token" "$etag" "$started_base"
# The check's own latency: one connection, one request at a time (nothing to share a read with).
CONNS=1 wrk_on "SQLite, one server, 1 connection" "$sqlite_pid" "$token" "$etag" "$sqlite_base"
CONNS=1 wrk_on "SQLite, API-only, 1 connection" "$started_pid" "$token" "$etag" "$started_base"
kill "$started_pid" "$sqlite_pid"

# PostgreSQL: the demo server (replica A), then replica B beside it.
start_demo pg-a "$pg_url"
a_pid="$demo_pid"
a_base="$demo_base"
wrk_on "PostgreSQL, one replica" "$a_pid" "$token" "$etag" "$a_base"
CONNS=1 wrk_on "PostgreSQL, one replica, 1 connection" "$a_pid" "$token" "$etag" "$a_base"
start_server pg-b "$bin/server" --workers 0 --db "$pg_url"
b_pid="$started_pid"
b_base="$started_base"
wrk_on "PostgreSQL, two replicas" "$a_pid $b_pid" "$token" "$etag" "$a_base" "$b_base"
kill "$a_pid" "$b_pid"

echo
echo "plan polls (304), wrk -t1, 32 connections in all unless said, ${secs} s:"
printf '%-40s %10s %9s %9s %14s %14s\n' "setup" "req/s" "p50" "p99" "server µs/req" "cluster µs/req"
printf '%s\n' "${rows[@]}"

# Uploads per second: the load harness starts its own servers (and its own cluster).
echo
for setup in "--db sqlite --replicas 1" "--db postgres --replicas 1" "--db postgres --replicas 2"; do
    echo "== load $setup"
    # shellcheck disable=SC2086
    "$bin/load" --robots 200 --secs $((secs * 2)) --poll-secs 1 --upload-every 2 $setup | sed 's/^/   /'
done
