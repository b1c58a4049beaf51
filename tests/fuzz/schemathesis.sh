#!/usr/bin/env bash
# An outside fuzzer against a live coordinator: schemathesis drives every operation
# of /v1/openapi.json with generated (valid and invalid) requests and fails on any
# 5xx, any reply its document does not describe, or any reply slower than 1 s.
#
# Usage: tests/fuzz/schemathesis.sh [RELNAV_BINARY]
#   RELNAV_BINARY       the relnav binary (default: $CARGO_TARGET_DIR or target, debug/relnav)
#   FUZZ_EXAMPLES=N     generated cases per operation (default 400: about 6,000 requests, under a minute on 2 cores)
#   FUZZ_SEED=N         the seed (default 12), so a run can be repeated
# Installs schemathesis (pinned) with `pip install --user` when it is missing; needs
# python3 with pip and access to PyPI for that once. Traffic goes to 127.0.0.1 only.
set -euo pipefail
cd "$(dirname "$0")/../.."

SCHEMATHESIS_VERSION=4.32.5
examples="${FUZZ_EXAMPLES:-400}"
seed="${FUZZ_SEED:-12}"
binary="${1:-${CARGO_TARGET_DIR:-target}/debug/relnav}"
[[ -x "$binary" ]] || { echo "fuzz: no relnav binary at $binary (cargo build first)" >&2; exit 1; }

user_bin="$(python3 -m site --user-base)/bin"
installed="$(python3 -c 'import importlib.metadata as m; print(m.version("schemathesis"))' 2>/dev/null || true)"
if [[ "$installed" != "$SCHEMATHESIS_VERSION" ]]; then
    echo "fuzz: installing schemathesis $SCHEMATHESIS_VERSION (found: ${installed:-none})"
    python3 -m pip install --user --quiet --disable-pip-version-check "schemathesis==$SCHEMATHESIS_VERSION"
fi

work="$(mktemp -d)"
server_pid=""
cleanup() {
    if [[ -n "$server_pid" ]]; then kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; fi
    rm -rf "$work"
}
trap cleanup EXIT

# A fresh coordinator on ephemeral loopback ports; its first line names them.
RELNAV_LOG=warn "$binary" server --db "$work/relnav.db" --listen 127.0.0.1:0 --grpc-listen 127.0.0.1:0 \
    > "$work/server.out" 2> "$work/server.err" &
server_pid=$!
for _ in $(seq 100); do
    grep -q 'rest=' "$work/server.out" 2>/dev/null && break
    kill -0 "$server_pid" 2>/dev/null || { cat "$work/server.err" >&2; echo "fuzz: the server exited" >&2; exit 1; }
    sleep 0.1
done
rest="$(grep -o 'rest=[^ ]*' "$work/server.out" | head -1 | cut -d= -f2)"
[[ -n "$rest" ]] || { echo "fuzz: the server printed no address" >&2; exit 1; }
base="http://$rest"

# Something to find: a sweep (queued runs, no worker), so ids 1 and up exist.
curl -fsS -X POST "$base/v1/sweeps" -H 'Content-Type: application/yaml' \
    --data-binary $'name: fuzz\nkind: nav.eval\ngrid: { policy: [orca, dsoa] }\nseeds: [0, 1]\n' > /dev/null

echo "fuzz: schemathesis $SCHEMATHESIS_VERSION against $base, $examples examples per operation, seed $seed"
started=$SECONDS
status=0
"$user_bin/schemathesis" --config-file tests/fuzz/schemathesis.toml run "$base/v1/openapi.json" \
    --checks not_a_server_error,status_code_conformance,content_type_conformance,response_headers_conformance,response_schema_conformance,negative_data_rejection \
    --max-response-time 1 \
    --max-examples "$examples" \
    --seed "$seed" \
    --generation-database none \
    --workers 2 \
    --request-timeout 10 \
    --no-color \
    --report junit --report-dir "$work/report" || status=$?
echo "fuzz: $((SECONDS - started)) s"

if ! kill -0 "$server_pid" 2>/dev/null; then
    echo "fuzz: the server died during the run" >&2
    cat "$work/server.err" >&2
    exit 1
fi
if [[ "$status" -ne 0 ]]; then
    grep -i -E 'error|panic' "$work/server.err" | tail -20 >&2 || true
    echo "fuzz: schemathesis found failures (exit $status)" >&2
fi
exit "$status"
