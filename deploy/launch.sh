#!/usr/bin/env bash
# Start the ma2k bus on separate machines over ssh, run one distributed plan, stop it all.
#
#   deploy/launch.sh [--secure DIR] [--robot ROBOT_HOST] ROUTER_HOST SEARCHER_HOST_1 SEARCHER_HOST_2 [ma2k plan arguments...]
#
# Each host needs this repository at $MA2K_DIR (default ~/ma2k_bus) set up with the
# README's first command, and passwordless ssh from here. The router host must accept
# TCP $MA2K_PORT (default 7447) from the others; nothing else needs an open port (every
# process is a client of the router). The parent runs here. With --robot, a robot daemon
# (the simulated MA2000 controller) runs on ROBOT_HOST: add --execute to the plan's
# arguments to run the plan on it. With --secure DIR every process joins in the secure
# profile (mutual TLS, access control by role; deploy/README.md) with the credentials in
# DIR, made by `ma2k certs --out DIR --host ROUTER_HOST`: the same path on every host
# (relative paths are relative to MA2K_DIR there, to this checkout here). Examples:
#   deploy/launch.sh 198.18.0.1 198.18.0.3 198.18.0.4 --scenario one-wall --json
#   deploy/launch.sh --robot 198.18.0.5 198.18.0.1 198.18.0.3 198.18.0.4 --scenario one-wall --execute
# MA2K_SSH replaces the ssh command (e.g. "ssh -i KEY"); MA2K_BIN the ma2k command on every
# host, here included (default .venv/bin/ma2k in MA2K_DIR there, in this checkout here).
set -euo pipefail
usage() { sed -n '2,19p' "$0"; exit 2; }
robot=""
secure=""
while [ $# -gt 0 ]; do
    case "$1" in
        --robot) [ $# -ge 2 ] || usage; robot=$2; shift 2 ;;
        --secure) [ $# -ge 2 ] || usage; secure=$2; shift 2 ;;
        *) break ;;
    esac
done
[ $# -ge 3 ] || usage
router=$1; s1=$2; s2=$3; shift 3
dir=${MA2K_DIR:-'~/ma2k_bus'}
port=${MA2K_PORT:-7447}
proto=tcp
profile=()
if [ -n "$secure" ]; then
    proto=tls
    profile=(--secure "$secure")
fi
endpoint="$proto/$router:$port"
# exec: the background job's pid is ssh's own, so that cleanup's kill reaches it; -tt: the
# remote process has a terminal, and loses it (SIGHUP) when ssh goes
remote() { exec ${MA2K_SSH:-ssh} -tt -o BatchMode=yes "$1" "cd $dir && exec ${MA2K_BIN:-.venv/bin/ma2k} ${*:2}"; }
pids=()
cleanup() { kill "${pids[@]}" 2>/dev/null || true; wait 2>/dev/null || true; }
trap cleanup EXIT INT TERM
# the remote processes talk on stderr: stdout is the plan's (e.g. its --json)
remote "$router" router "${profile[@]}" --listen "$proto/0.0.0.0:$port" >&2 & pids+=($!)
remote "$s1" searcher "${profile[@]}" --connect "$endpoint" >&2 & pids+=($!)
remote "$s2" searcher "${profile[@]}" --connect "$endpoint" >&2 & pids+=($!)
if [ -n "$robot" ]; then
    remote "$robot" robotd "${profile[@]}" --connect "$endpoint" >&2 & pids+=($!)
fi
# the parent waits (up to --find-timeout) for both searchers' liveliness tokens, and with
# --execute for the robot daemon to answer
"${MA2K_BIN:-$(dirname "$0")/../.venv/bin/ma2k}" plan --distributed "${profile[@]}" --connect "$endpoint" \
    --find-timeout 60 "$@"
