#!/usr/bin/env bash
# Start the ma2k bus on separate machines over ssh, run one distributed plan, stop it all.
#
#   deploy/launch.sh ROUTER_HOST SEARCHER_HOST_1 SEARCHER_HOST_2 [ma2k plan arguments...]
#
# Each host needs this repository at $MA2K_DIR (default ~/ma2k_bus) set up with the
# README's first command, and passwordless ssh from here. The router host must accept
# TCP 7447 from the others; nothing else needs an open port (every process is a client
# of the router). The parent runs here. Example:
#   deploy/launch.sh 10.0.0.1 10.0.0.2 10.0.0.3 --scenario one-wall --json
set -euo pipefail
if [ $# -lt 3 ]; then
    sed -n '2,12p' "$0"; exit 2
fi
router=$1; s1=$2; s2=$3; shift 3
dir=${MA2K_DIR:-'~/ma2k_bus'}
endpoint="tcp/$router:7447"
remote() { ssh -o BatchMode=yes "$1" "cd $dir && exec .venv/bin/ma2k ${*:2}"; }
pids=()
cleanup() { kill "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM
remote "$router" router --listen "tcp/0.0.0.0:7447" & pids+=($!)
remote "$s1" searcher --connect "$endpoint" & pids+=($!)
remote "$s2" searcher --connect "$endpoint" & pids+=($!)
# the parent waits (up to --find-timeout) for both searchers' liveliness tokens
"$(dirname "$0")/../.venv/bin/ma2k" plan --distributed --connect "$endpoint" --find-timeout 60 "$@"
