#!/usr/bin/env bash
# Schemathesis against /api/v1/openapi.json (issue 7): the release server with --demo on a fresh
# database, an admin's and a therapist's personal tokens from demo-credentials.json; checks: no
# 5xx, responses conform to the schema (status codes, content types, bodies).
#   scripts/schemathesis.sh                 # 100 examples per operation and role, every check
#   EXAMPLES=1000 scripts/schemathesis.sh
#   CHECKS=not_a_server_error PROFILE=debug EXAMPLES=20 scripts/schemathesis.sh   # what CI runs
# Installs schemathesis into .venv-schemathesis (PyPI) on first use.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${SCHEMATHESIS_VENV:-.venv-schemathesis}"
if [ ! -x "$venv/bin/schemathesis" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q schemathesis
fi
# PROFILE=debug reuses the binary `cargo test` built (CI); the default is the release server.
profile="${PROFILE:-release}"
if [ "$profile" = release ]; then cargo build --release -q -p server --bin server; else cargo build -q -p server --bin server; fi
target_dir="${CARGO_TARGET_DIR:-target}"
work="$(mktemp -d)"
trap 'kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; rm -rf "$work"' EXIT
ROBOTA_LOG=warn "$target_dir/$profile/server" --demo --db "$work/robota.db" --listen 127.0.0.1:0 \
  >"$work/stdout" 2>"$work/stderr" &
server_pid=$!
for _ in $(seq 600); do
  grep -q '^listening on ' "$work/stdout" 2>/dev/null && break
  sleep 0.2
done
base="$(sed -n 's/^listening on //p' "$work/stdout" | head -1)"
[ -n "$base" ] || { cat "$work/stderr"; exit 1; }
token() { python3 -c "import json,sys; c=json.load(open('$work/demo-credentials.json')); print(next(s['api_token'] for s in c['staff'] if s['role']==sys.argv[1]))" "$1"; }
status=0
for role in therapist admin; do
  echo "== schemathesis as $role against $base"
  "$venv/bin/schemathesis" run "$base/api/v1/openapi.json" \
    --url "$base" \
    --header "Authorization: Bearer $(token "$role")" \
    --checks "${CHECKS:-not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance}" \
    --max-examples "${EXAMPLES:-100}" \
    --no-color "$@" || status=$?
done
if grep -q ' ERROR \| panicked' "$work/stderr"; then
  echo "server logged errors:"; grep ' ERROR \| panicked' "$work/stderr" | head -20; status=1
fi
exit $status
