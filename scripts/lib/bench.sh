# Shared by the benchmark scripts (sourced, not run): check the tools, start a demo server and
# wait for its inference jobs, read a process's CPU time, run wrk and digest its output. The
# caller sets `tmp` (a scratch directory), `pids` (an array of processes its cleanup kills) and
# `secs` before starting servers or running wrk.

# need_tools SCRIPT TOOL…: exits naming the first tool that is missing.
need_tools() {
    local script="$1" tool
    shift
    for tool in "$@"; do
        command -v "$tool" >/dev/null || { echo "$script: $tool is missing (apt-get install -y $tool)" >&2; exit 1; }
    done
}

# CPU nanoseconds of process $1 so far, all its threads (ended ones too): utime + stime of
# /proc/PID/stat, in clock ticks.
tick_ns=$((1000000000 / $(getconf CLK_TCK)))
cpu_ns() { awk -v t="$tick_ns" '{ printf "%.0f", ($14 + $15) * t }' /proc/"$1"/stat; }

# The CPU nanoseconds of several processes ($@), summed.
cpu_ns_sum() {
    local total=0 p
    for p in "$@"; do total=$((total + $(cpu_ns "$p" 2>/dev/null || echo 0))); done
    echo "$total"
}

# start_server NAME BIN ARGS…: starts `BIN ARGS… --listen 127.0.0.1:0` with its working
# directory `$tmp/NAME` (where a demo on PostgreSQL writes data/demo-credentials.json), waits for
# its "listening on" line, and sets `started_pid` and `started_base`.
start_server() {
    local name="$1" bin
    bin="$(realpath "$2")"
    shift 2
    mkdir -p "$tmp/$name"
    (cd "$tmp/$name" && exec "$bin" "$@" --listen 127.0.0.1:0 >"$tmp/$name.out" 2>"$tmp/$name.log") &
    started_pid="$!"
    pids+=("$started_pid")
    for _ in $(seq 600); do
        grep -q '^listening on ' "$tmp/$name.out" 2>/dev/null && break
        sleep 0.1
    done
    started_base="$(sed -n 's/^listening on //p' "$tmp/$name.out")"
    [ -n "$started_base" ] || { echo "bench: server $name did not start" >&2; cat "$tmp/$name.log" >&2; exit 1; }
}

# wait_for_jobs BASE CREDS: waits until no demo patient has a queued or running inference job
# (so plans stay the same and no worker competes for the CPU).
wait_for_jobs() {
    local base="$1" creds="$2" therapist open n p
    therapist="$(jq -r '.staff[] | select(.role == "therapist") | .api_token' "$creds")"
    for _ in $(seq 1200); do
        open=0
        for p in $(jq -r '.patients[].patient_id' "$creds"); do
            n="$(curl -fsS -H "Authorization: Bearer $therapist" "$base/api/v1/patients/$p/jobs" \
                | jq '[.[] | select(.state == "queued" or .state == "running")] | length')"
            open=$((open + n))
        done
        [ "$open" -eq 0 ] && return 0
        sleep 0.5
    done
    echo "bench: inference jobs did not finish" >&2
    exit 1
}

# start_demo NAME DB: a demo server (`start_server NAME … --demo --db DB`) whose jobs have
# drained; sets `demo_pid`, `demo_base`, `creds` (its credentials file), and `token` and `etag`
# (its first robot's token and plan ETag).
start_demo() {
    local name="$1" db="$2"
    start_server "$name" "$bin/server" --demo --db "$db"
    demo_pid="$started_pid"
    demo_base="$started_base"
    # Beside a SQLite file; under the working directory (data/) for PostgreSQL.
    case "$db" in
        postgres://*) creds="$tmp/$name/data/demo-credentials.json" ;;
        *) creds="$(dirname "$db")/demo-credentials.json" ;;
    esac
    wait_for_jobs "$demo_base" "$creds"
    token="$(jq -r '.robots[0].token' "$creds")"
    etag="$(curl -fsS -D - -o /dev/null -H "Authorization: Bearer $token" "$demo_base/api/v1/robot/plan" \
        | sed -n 's/^[Ee][Tt][Aa][Gg]: *//p' | tr -d '\r')"
}

# wrk_digest OUT N_CPU_NS: from wrk's output, "req/s p50 p99 cpu-µs/req requests".
wrk_digest() {
    local out="$1" cpu="$2" n
    n="$(awk '/requests in/ {print $1}' <<<"$out")"
    awk -v c="$cpu" -v n="$n" '
        /^Requests\/sec:/ { rps = $2 }
        $1 == "50%" { p50 = $2 }
        $1 == "99%" { p99 = $2 }
        END { printf "%s %s %s %.1f %d", rps, p50, p99, c / 1000 / n, n }' <<<"$out"
}

# wrk_lines OUT: wrk's lines worth keeping, indented.
wrk_lines() {
    grep -E 'Latency|Req/Sec|requests in|Requests/sec|Transfer/sec|50%|99%|Socket errors|Non-2xx' <<<"$1" | sed 's/^/   /'
}
