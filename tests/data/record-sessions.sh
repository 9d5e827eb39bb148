#!/usr/bin/env bash
# Regenerates the recorded sessions in this folder with the project's own commands:
# a router, two searchers, a recorder, and one distributed lockstep plan of one-wall.
# Run from the repository root with the venv set up: bash tests/data/record-sessions.sh
set -euo pipefail
py=.venv/bin/python
port=$($py -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
ep="tcp/127.0.0.1:$port"
pids=()
trap 'kill "${pids[@]}" 2>/dev/null; wait' EXIT
$py -m ma2k_bus.cli router --listen "$ep" >/dev/null & pids+=($!)
$py -m ma2k_bus.cli searcher --id rec-a --connect "$ep" 2>/dev/null & pids+=($!)
$py -m ma2k_bus.cli searcher --id rec-b --connect "$ep" 2>/dev/null & pids+=($!)
log=$(mktemp)
$py -m ma2k_bus.cli record --connect "$ep" --out tests/data/one-wall-lockstep.mcap >"$log" & rec=$!
# plan only once the recorder says its subscriber is declared (it prints after that), so
# the requests, published first, are recorded too
until grep -q "recording" "$log"; do sleep 0.1; done
$py -m ma2k_bus.cli plan --scenario one-wall --distributed --connect "$ep" --no-speedup --find-timeout 30 \
    --json-out tests/data/one-wall-lockstep.json >/dev/null
kill -INT $rec; wait $rec
