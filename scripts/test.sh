#!/usr/bin/env bash
# Every test, on a fresh Debian machine with Rust: installs what the tests need and is missing,
# then runs `cargo test --workspace` (extra arguments are passed on to it). The README's test
# command, and what .ci/run runs.
#   scripts/test.sh
#   scripts/test.sh -- --nocapture
set -euo pipefail
cd "$(dirname "$0")/.."

# The browser test (tests/browser) drives Debian's Chromium through chromedriver; the process
# tests stop servers with SIGTERM through `kill` (procps, missing from minimal images); the
# interop test (tests/interop) makes Python virtual environments (python3-venv); the e2e tests
# run a PostgreSQL server of their own (postgresql).
missing=()
command -v chromium >/dev/null || missing+=(chromium)
command -v chromedriver >/dev/null || missing+=(chromium-driver)
type -P kill >/dev/null || missing+=(procps)
command -v python3 >/dev/null || missing+=(python3)
python3 -c 'import ensurepip, venv' 2>/dev/null || missing+=(python3-venv)
# The e2e tests start their own PostgreSQL cluster (tests/support/testdb.rs): the check that
# both migration sets agree runs always, every suite with ROBOTA_TEST_DB=postgres.
compgen -G '/usr/lib/postgresql/*/bin/initdb' >/dev/null || command -v pg_config >/dev/null \
  || missing+=(postgresql)
if [ "${#missing[@]}" -gt 0 ]; then
  echo "scripts/test.sh: installing ${missing[*]} (apt-get)" >&2
  sudo=()
  if [ "$(id -u)" -ne 0 ]; then sudo=(sudo); fi
  "${sudo[@]}" apt-get update
  "${sudo[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
fi

cargo test --workspace "$@"
