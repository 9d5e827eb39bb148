"""The ``ma2k`` command: a thin layer that parses arguments and calls the library.

Exit status: 0 success, 1 a plan that did not solve (reason on stderr), 2 bad usage or
configuration (reason on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

from ma2k_bus.arm.model import load_arm
from ma2k_bus.errors import ConfigError, Ma2kError
from ma2k_bus.planner import HEURISTICS, PlanOptions, PlanResult, plan
from ma2k_bus.world.scenario import SHIPPED, load_scenario

DESCRIPTION = """\
Plan collision-free motions for the TecQuipment MA2000 arm and run them: an A* search in
the arm's configuration space, sequential or as two searchers (in one process, or as two
processes on any hosts exchanging node batches over a Zenoh bus), and a robot daemon that
executes the plan on the arm's controller (a simulator)."""

EPILOG = """\
Start with: ma2k plan --scenario one-wall (add --distributed --spawn --execute for the
whole system on this machine). Commands that join the bus connect to tcp/127.0.0.1:7447
unless told otherwise (--connect, --config). Exit status: 0 success, 1 a plan or an
execution that did not succeed, 2 bad usage or configuration (one line on stderr says why),
130 interrupted.
`ma2k COMMAND --help` tells each command's options."""


#: defaults of the plan options that only some plans use (None in the parser, so that an
#: option given where it does nothing can be refused)
_PLAN_DEFAULTS: dict[str, Any] = {"mode": "lockstep", "k3": 1.0, "k4": 100.0, "k5": 4, "find_timeout": 10.0,
                                  "robot_id": "ma2000", "meet": "best", "meet_rounds": 33, "lag": 4}
_BI_ONLY = ("k3", "k4", "k5", "meet", "meet_rounds", "lag")


def _guide_blind(result: Any) -> str:
    """A sentence when a guide grid of the plan saw no route to its target (its search then
    ordered the nodes by the straight distance), else ""."""
    guide = result.extra.get("guide")
    sides = ([("the", guide)] if guide and "spacing" in guide
             else [(f"{side}'s", g) for side, g in sorted((guide or {}).items()) if g])
    blind = [who for who, g in sides if not g["sees_target"]]
    if not blind:
        return ""
    return (f"{' and '.join(blind)} guide grid (spacing {sides[0][1]['spacing']}) saw no route to its "
            "target from any of its points: the search ordered its nodes by the straight distance; "
            "a finer --guide-spacing may see one")


def _add_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan a collision-free continuous-path step",
                       description="Plan a collision-free continuous-path step for the arm: sequential A* "
                                   "by default, both searchers in this process with --bidirectional, two "
                                   "searcher processes over the bus with --distributed; --execute runs it "
                                   "on a robot daemon.")
    p.add_argument("--scenario", required=True, help=f"a shipped name ({', '.join(SHIPPED)}) or a file")
    p.add_argument("--arm", help="arm model TOML file (default: the shipped MA2000 model)")
    p.add_argument("--collision", choices=("wrist-centre", "whole-arm"),
                   help="collision model: the wrist centre alone (the original work's) or the whole arm "
                        "with its hand and a padding (default: the scenario's; a file without the key: whole-arm)")
    p.add_argument("--padding", type=float, metavar="MM",
                   help="whole-arm model: margin kept around every box and above the floor, mm "
                        "(default: the scenario's padding_mm, else 20)")
    p.add_argument("--heuristic", choices=sorted(HEURISTICS),
                   help="K1 and K2 of the original thesis's heuristics: A (1, 1), B (1, 1.668), C (1, 100)")
    p.add_argument("--distance", choices=("grid", "straight"),
                   help="the heuristic's distance to the goal: grid (the length of a coarse grid's free route "
                        "around the obstacles, worked out before the search) or straight (the original thesis's "
                        "Chebyshev distance) (default: the scenario's; a file without the key: grid)")
    p.add_argument("--guide-spacing", type=int, metavar="UNITS",
                   help="with --distance grid: the grid's spacing in reference units (default 48)")
    p.add_argument("--k1", type=float, help="weight of the deviation term (default: scenario's)")
    p.add_argument("--k2", type=float, help="weight of the distance term (default: scenario's)")
    p.add_argument("--step", type=int, help="micro-step amplitude, units (default: scenario's)")
    p.add_argument("--triad", choices=("variable", "fixed"), default="variable",
                   help="the production rules' directions: variable (E1 towards the goal from each node, "
                        "the default) or fixed (E1 along the start-goal line)")
    p.add_argument("--repeat-tol", type=int, help="repeat tolerance, units (default: step - 1)")
    p.add_argument("--max-nodes", type=int, default=1_000_000,
                   help="limit on nodes generated (default 1000000)")
    p.add_argument("--timeout", type=float,
                   help="limit on planning time, seconds (default: none; 60 with --distributed)")
    p.add_argument("--no-shortcut", dest="shortcut", action="store_false",
                   help="follow the search's nodes instead of the shortcut route")
    p.add_argument("--no-polish", dest="polish", action="store_false",
                   help="keep a bidirectional or distributed plan's joined path as the trees made it "
                        "(by default short searches between its vertices take out detours)")
    p.add_argument("--polish", dest="polish_sequential", action="store_true",
                   help="polish a sequential plan's route too (by default only a joined path is "
                        "polished: the sequential plan stays the fast reference)")
    p.add_argument("--out", help="write the plan as a sequence file (.ma2kseq)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--json-out", help="also write that JSON object to this file")
    p.add_argument("--plot", help="draw the plan: joints, the wrist-centre path among the obstacles, its "
                                  "distance to them (.png, .svg or .pdf)")
    b = p.add_argument_group("bidirectional search")
    b.add_argument("--bidirectional", action="store_true",
                   help="both searchers in this process, lockstep (the distributed run's reference)")
    b.add_argument("--distributed", action="store_true", help="two searcher processes over Zenoh")
    b.add_argument("--spawn", action="store_true",
                   help="run an embedded router and what the plan needs on it (two searchers with "
                        "--distributed, a robot daemon with --execute), then stop them")
    b.add_argument("--mode", choices=("lockstep", "free"),
                   help="with --distributed: lockstep (the default: the sides exchange batches in step, "
                        "the result is repeatable) or free (poll, never wait; not repeatable)")
    b.add_argument("--k3", type=float, help="weight of the distance to the other tree (default 1)")
    b.add_argument("--k4", type=float, help="weight of the nearest opposite node's depth (default 100)")
    b.add_argument("--k5", type=int, help="expansions between exchanges (default 4)")
    b.add_argument("--meet", choices=("best", "first"),
                   help="how the search ends: best (the default: search on after the first meeting for "
                        "--meet-rounds and join the cheapest meeting of the two trees) or first (at the first "
                        "meeting, the original thesis's termination)")
    b.add_argument("--meet-rounds", type=int, dest="meet_rounds",
                   help="with --meet best: the rounds searched on after the first meeting, in percent of the "
                        "rounds before it (0..1000, default 33)")
    b.add_argument("--lag", type=int,
                   help="lockstep: round r takes in the other side's batch of round r - LAG, so a side waits "
                        "only when the other is more than LAG rounds behind (1..64, default 4; 1 is the "
                        "original thesis's schedule)")
    b.add_argument("--find-timeout", type=float,
                   help="seconds to wait for two searchers or for the robot daemon (default 10)")
    b.add_argument("--execute", action="store_true",
                   help="hand the micro-steps to the robot daemon and report the final position error")
    b.add_argument("--robot-id", help="with --execute: the robot daemon to execute on (default ma2000)")
    b.add_argument("--no-speedup", action="store_true",
                   help="skip the sequential run that the speedup in the stats is measured against")
    _add_bus(p)


def _choices(text: str, option: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
    """A comma-separated list of some of ``allowed``; :class:`ConfigError` naming ``option``."""
    items = tuple(v.strip() for v in text.split(",") if v.strip())
    bad = [v for v in items if v not in allowed]
    if bad or not items:
        raise ConfigError(f"{option} takes a comma-separated list of {', '.join(allowed)}, not {text!r}")
    return items


def _int_list(text: str, option: str, lo: int, hi: int) -> list[int]:
    """A comma-separated list of integers lo..hi; :class:`ConfigError` naming ``option``."""
    try:
        items = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        items = []
    if not items or not all(lo <= v <= hi for v in items):
        raise ConfigError(f"{option} takes a comma-separated list of integers {lo}..{hi}, not {text!r}")
    return items


def plan_usage(args: argparse.Namespace) -> None:
    """:class:`ConfigError` for plan options that contradict each other or would be ignored;
    then the defaults of the options left out are filled in."""
    bidirectional = args.bidirectional or args.distributed
    bus = args.distributed or args.execute
    given = {name for name in _PLAN_DEFAULTS if getattr(args, name) is not None}
    problem = None
    if args.bidirectional and args.distributed:
        problem = ("--bidirectional runs both searchers in this process, --distributed runs them as two "
                   "processes over the bus: give one of them")
    elif args.spawn and not bus:
        problem = ("--spawn starts what the plan needs on the bus (searchers for --distributed, a robot "
                   "daemon for --execute): add one of them or leave --spawn out")
    elif args.spawn and (args.connect or args.listen or args.config):
        problem = "--spawn runs its own router on loopback: --connect, --listen and --config have no use with it"
    elif args.polish_sequential and not args.polish:
        problem = "--polish and --no-polish contradict each other: give one of them"
    elif args.polish_sequential and not args.shortcut:
        problem = "--polish works on the shortcut route: it has no use with --no-shortcut"
    elif args.polish_sequential and bidirectional:
        problem = ("--polish is for a sequential plan: a bidirectional or distributed plan's joined "
                   "path is polished anyway (--no-polish keeps it as the trees made it)")
    elif args.heuristic and (args.k1 is not None or args.k2 is not None):
        problem = f"--heuristic {args.heuristic} sets both K1 and K2: give it or --k1/--k2, not both"
    elif args.bidirectional and args.mode == "free":
        problem = "--mode free needs --distributed: the in-process --bidirectional run is lockstep only"
    elif not args.distributed and "mode" in given:
        problem = "--mode is the exchange of the distributed searchers: add --distributed"
    elif not bidirectional and (given & set(_BI_ONLY) or args.no_speedup):
        opt = next(f"--{k.replace('_', '-')}" for k in _BI_ONLY if k in given) if given & set(_BI_ONLY) \
            else "--no-speedup"
        problem = f"{opt} is an option of the bidirectional search: add --bidirectional or --distributed"
    elif not args.execute and "robot_id" in given:
        problem = "--robot-id names the robot daemon that --execute hands the plan to: add --execute"
    elif not bus and "find_timeout" in given:
        problem = "--find-timeout bounds the wait for searchers (--distributed) or a robot daemon (--execute)"
    elif not bus and (args.connect or args.listen or args.config or args.secure):
        problem = "the bus options (--connect, --listen, --config, --secure) are for --distributed and --execute"
    if problem:
        raise ConfigError(problem)
    for name, value in _PLAN_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    _positive(args, "find_timeout")


def _positive(args: argparse.Namespace, *names: str) -> None:
    """:class:`ConfigError` unless each option named is (absent or) a finite number > 0."""
    for name in names:
        value = getattr(args, name, None)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ConfigError(f"--{name.replace('_', '-')} must be a positive number, not {value:g}")


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks (say which, or --vs ompl)")
    p.add_argument("--vs", choices=("ompl",), help="compare with OMPL's RRTConnect (needs the ompl extra)")
    p.add_argument("--seeds", type=int, help="with --vs ompl: OMPL runs per scenario (default 10)")
    p.add_argument("--json", dest="vs_json", action="store_true", help="with --vs ompl: one JSON object per line")
    which = p.add_subparsers(dest="which")
    s = which.add_parser("sequential", help="scenarios × heuristics A/B/C, and the repeat tolerance")
    s.add_argument("--json", action="store_true", help="one JSON object per line")
    s.add_argument("--scenario", action="append", help="only this scenario (repeatable; default: all shipped)")
    s.add_argument("--repeats", type=int, default=3, help="runs per row; the fastest is kept (default 3)")
    g = which.add_parser("guide", help="the heuristic's distance: straight, and the guide grid at several spacings")
    g.add_argument("--json", action="store_true", help="one JSON object per line")
    g.add_argument("--scenario", action="append", help="only this scenario (repeatable; default: all shipped)")
    d = which.add_parser("distributed", help="the parallel experiment: scenarios × A/B/C × mode × placement")
    d.add_argument("--json", action="store_true", help="one JSON object per line")
    d.add_argument("--scenario", action="append", help="only this scenario (repeatable; default: all shipped)")
    d.add_argument("--in-process-only", action="store_true", help="skip the runs over Zenoh")
    d.add_argument("--repeats", type=int, default=1, help="runs per row; the fastest is kept (default 1)")
    d.add_argument("--heuristic", default="A,B,C", help="parallel heuristics, comma-separated (default A,B,C)")
    d.add_argument("--meet", default="best,first", help="meetings, comma-separated (default best,first)")
    d.add_argument("--lag", default="1", help="lockstep lags, comma-separated (default 1)")
    d.add_argument("--k5", default="4", help="expansions per round, comma-separated (default 4)")
    d.add_argument("--mode", default="lockstep,free", help="exchange modes over the bus (default lockstep,free)")
    d.add_argument("--pool", action="store_true",
                   help="instead: 4 searchers serving 8 one-wall plans from 1, 2 and 4 concurrent parents (plans/s)")
    d.add_argument("--connect", metavar="ENDPOINT",
                   help="plan on the searchers behind this router (with --prefix) instead of starting two here: "
                        "run it where a parent would run")
    d.add_argument("--prefix", default=None, help="with --connect: the searchers' key prefix (default ma2k)")
    d.add_argument("--hosts", action="store_true",
                   help="instead: router, searchers and parent each on a host of its own, made as network "
                        "namespaces (needs root; defaults: three-obstacles, C, best, lag 4, K5 4 and 100)")
    m = which.add_parser("meeting", help="meeting first and best (rounds after the first meeting): path and nodes")
    m.add_argument("--json", action="store_true", help="one JSON object per line")
    m.add_argument("--scenario", action="append", help="only this scenario (repeatable; default: all shipped)")
    b = which.add_parser("bus", help="one lockstep round over the bus, without the search")
    b.add_argument("--json", action="store_true", help="one JSON object per line")
    b.add_argument("--rounds", type=int, default=1000, help="lockstep rounds to time (default 1000)")
    b.add_argument("--nodes", type=int, default=6, help="nodes per batch (default 6)")
    b.add_argument("--direct", action="store_true",
                   help="no router: one probe listens as a peer, the other connects to it (a direct link)")
    _add_bus(b)
    c = which.add_parser("controller", help="the controller simulator: ticks/s and tracking error")
    c.add_argument("--json", action="store_true", help="one JSON object per line")
    r = which.add_parser("report", help="run every benchmark and write docs/BENCHMARKS.md")
    r.add_argument("--out", default="docs/BENCHMARKS.md", help="the page to write (default docs/BENCHMARKS.md)")
    r.add_argument("--nodes", type=int, default=1_000_000, help="node limit of the memory run (default 1000000)")
    wa = which.add_parser("wholearm", help="the whole-arm model: cost per node beside the wrist centre's, "
                                           "OMPL with the same check, what tracking takes of the padding")
    wa.add_argument("--json", action="store_true", help="one JSON object")
    wa.add_argument("--seeds", dest="wholearm_seeds", type=int, default=10,
                    help="OMPL runs per scenario (default 10)")
    k = which.add_parser("kernel", help="the compiled kernel: compile and load times, cost per node, batch codec")
    k.add_argument("--json", action="store_true", help="one JSON object")
    k.add_argument("--no-compile", action="store_true", help="skip the run with an empty cache")
    m = which.add_parser("memory", help="peak memory per node on a search driven to N nodes")
    m.add_argument("--nodes", type=int, default=1_000_000,
                   help="nodes to generate before the search is stopped (default 1000000)")
    m.add_argument("--json", action="store_true", help="one JSON object")
    m.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)


def _add_parent_watch(p: argparse.ArgumentParser) -> None:
    # for the processes `plan --spawn` starts: stop when standard input reaches its end, as
    # it does when that parent is gone, however it went (even killed outright)
    p.add_argument("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)


def _add_bus(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("bus")
    g.add_argument("--connect", action="append",
                   help="Zenoh endpoint to connect to (repeatable; default tcp/127.0.0.1:7447)")
    g.add_argument("--listen", action="append", help="Zenoh endpoint to listen on (repeatable)")
    g.add_argument("--config", help="a Zenoh json5 configuration file")
    g.add_argument("--prefix", default="ma2k", help="key prefix shared by the system's processes (default ma2k)")
    g.add_argument("--secure", metavar="DIR",
                   help="join in the secure profile with this command's role's credentials from DIR (ma2k certs); "
                        "TLS endpoints only")


def _bus_options(args: argparse.Namespace, *, mode: str = "client", default_connect: bool = True,
                 connect_timeout_s: float | None = None) -> Any:
    from ma2k_bus.bus import DEFAULT_ENDPOINT, BusOptions
    from ma2k_bus.proto import keys
    # names that go into key expressions are judged before any wait for the router
    keys.everything(args.prefix)
    if getattr(args, "robot_id", None):
        keys.robot_token(args.robot_id, args.prefix)
    if args.command == "searcher" and args.id:
        keys.searcher_token(args.id, args.prefix)
    if args.secure:
        from ma2k_bus.bus import secure
        return secure.bus_options(args.secure, secure.COMMAND_ROLES[args.command], prefix=args.prefix,
                                  connect=args.connect or (), listen=args.listen or (), config_file=args.config,
                                  connect_timeout_s=connect_timeout_s)
    connect = tuple(args.connect or ((DEFAULT_ENDPOINT,) if default_connect and not args.config else ()))
    return BusOptions(connect=connect, listen=tuple(args.listen or ()), config_file=args.config, mode=mode,
                      connect_timeout_s=connect_timeout_s)


def parser() -> argparse.ArgumentParser:
    from ma2k_bus import __version__
    ap = argparse.ArgumentParser(prog="ma2k", description=DESCRIPTION, epilog=EPILOG,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"ma2k {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_plan(sub)
    _add_bench(sub)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    sw = sub.add_parser("sweep", help="the original thesis's parameter studies: CSV and PNG figures")
    sw.add_argument("--out", default="out/sweep", help="folder for the CSV and PNG files (default out/sweep)")
    sw.add_argument("--scenario", default="one-wall",
                    help="the workspace of the K1-K5 studies and the trees (default one-wall)")
    sw.add_argument("--quick", action="store_true", help="a small grid (a smoke run)")
    res = sub.add_parser("results", help="run the studies and the OMPL comparison, write docs/RESULTS.md")
    res.add_argument("--docs", help="where RESULTS.md and results/ go (default: docs, the project's "
                     "page; with --quick: out/results)")
    res.add_argument("--quick", action="store_true", help="small grids and few seeds (a smoke run)")
    srch = sub.add_parser("searcher", help="run a searcher process on the bus until stopped")
    srch.add_argument("--id", help="searcher id (default: a random one)")
    srch.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"),
                      help="what it logs on stderr (default INFO)")
    _add_parent_watch(srch)
    _add_bus(srch)
    rt = sub.add_parser("router", help="run a Zenoh router (the bus) until stopped")
    _add_bus(rt)
    rd = sub.add_parser("robotd", help="run the robot daemon (owns one controller) until stopped")
    rd.add_argument("--robot-id", default="ma2000",
                    help="the name plans are executed on (plan --robot-id; default ma2000)")
    rd.add_argument("--arm", help="arm model TOML file (default: the shipped MA2000 model)")
    rd.add_argument("--scenario", help="re-check every motion against this scenario's obstacles, with its collision model")
    rd.add_argument("--max-command-s", type=float, default=600.0,
                    help="the longest motion one command may run, seconds (default 600)")
    _add_parent_watch(rd)
    _add_bus(rd)
    rec = sub.add_parser("record", help="record every sample on the key space to an MCAP file")
    rec.add_argument("--out", required=True, help="the .mcap file to write")
    rec.add_argument("--session", help="record only this plan session")
    rec.add_argument("--duration", type=float, help="stop after this many seconds (default: on a signal)")
    _add_bus(rec)
    ct = sub.add_parser("certs", help="make the secure profile's credentials: a CA, a key and certificate per role")
    ct.add_argument("--out", required=True, help="folder to write them in (created)")
    ct.add_argument("--host", action="append",
                    help="a host name or IP address the router's certificate is valid for (repeatable; "
                         "default: 127.0.0.1 and localhost)")
    ct.add_argument("--days", type=int, default=365, help="validity of every certificate, days (1..3650)")
    ct.add_argument("--force", action="store_true", help="replace the credentials already in --out")
    ct.add_argument("--prefix", default="ma2k", help="key prefix of the access control in the written configurations")
    rep = sub.add_parser("replay", help="publish a recording's samples again")
    rep.add_argument("file", help="the .mcap recording (ma2k record)")
    pace = rep.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=float, default=1.0, help="pacing factor (2 = twice as fast)")
    pace.add_argument("--fast", action="store_true", help="as fast as possible")
    rep.add_argument("--keys", help="replay only samples whose key matches this key expression")
    _add_bus(rep)
    return ap


def results_folder(args: argparse.Namespace) -> str:
    """Where ``ma2k results`` writes: ``--docs``, else the project's docs/ for the documented
    regeneration and out/results for a smoke run (--quick), which must not overwrite them."""
    return args.docs or ("out/results" if args.quick else "docs")


def _write_sequence(result: PlanResult, arm_park: tuple[int, ...], path: str) -> None:
    from ma2k_bus.sequence import Sequence, Step, continuous_path_step, park_step, write_sequence
    assert result.start_units is not None
    seq = Sequence(steps=(park_step(arm_park),
                          Step(joints=tuple(int(v) for v in result.start_units)),
                          continuous_path_step([tuple(int(v) for v in row) for row in result.micro_steps])))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_sequence(path, seq)


def cmd_plan(args: argparse.Namespace) -> int:
    from ma2k_bus.outputs import check_writable
    plan_usage(args)
    if args.plot:  # its format and matplotlib, before any folder is made for it
        from ma2k_bus.plot import check_plot_target
        check_plot_target(args.plot)
    arm = load_arm(args.arm)
    from ma2k_bus.planner import with_model
    scenario = with_model(load_scenario(args.scenario), PlanOptions(collision=args.collision, padding_mm=args.padding))
    if args.padding is not None and scenario.collision != "whole-arm":
        raise ConfigError(f"--padding is the whole-arm model's margin; {scenario.name} is planned with the "
                          "wrist-centre model: add --collision whole-arm or leave --padding out")
    for what, path in (("the sequence", args.out), ("the JSON", args.json_out), ("the plot", args.plot)):
        if path:  # before the plan (and the arm's motion) rather than after it
            check_writable(path, what)
    k1, k2 = HEURISTICS[args.heuristic] if args.heuristic else (args.k1, args.k2)
    options = PlanOptions(k1=k1 if args.k1 is None else args.k1, k2=k2 if args.k2 is None else args.k2,
                          step=args.step, triad=args.triad, repeat_tolerance=args.repeat_tol,
                          max_nodes=args.max_nodes, timeout_s=args.timeout, shortcut=args.shortcut,
                          polish=args.polish, polish_sequential=args.polish_sequential,
                          distance=args.distance, guide_spacing=args.guide_spacing)
    if args.distributed or args.execute:  # the bus options (names, credentials) before the plan
        _bus_options(args)
    if args.distributed:  # the searchers would judge these only after the wait for them
        from ma2k_bus.planner import search_config
        from ma2k_bus.search.bidirectional import BiConfig
        BiConfig(search=search_config(scenario, arm, options), k3=args.k3, k4=args.k4, k5=args.k5,
                 meeting=args.meet, meeting_rounds=args.meet_rounds, lag=args.lag)
    from ma2k_bus.search.compiled import kernel
    kernel()  # compiled (once per install) or loaded before any searcher process is spawned
    spawned = None
    if args.spawn and args.execute:  # one embedded bus for the plan and its execution
        from ma2k_bus.parent.run import Spawned
        spawned = Spawned(args.prefix, robot=args.robot_id, secure=args.secure,
                          searchers=2 if args.distributed else 0)
        _say("plan", f"started a router on {spawned.endpoint}" + (", two searchers" if args.distributed else "")
             + f" and a robot daemon for robot {args.robot_id}")
        args.connect, args.spawn = [spawned.endpoint], False
    try:
        return _plan_and_report(args, arm, scenario, options, spawned=spawned is not None)
    finally:
        if spawned is not None:
            spawned.close()


def _say(command: str, line: str) -> None:
    """A line for the user on stderr, at once: what the command waits for or is doing."""
    print(f"ma2k {command}: {line}", file=sys.stderr, flush=True)


def _where(options: Any) -> str:
    """The endpoints a session connects to, in words."""
    return ", ".join(options.connect) or f"the endpoints in {options.config_file}"


def _join(args: argparse.Namespace, options: Any, *, hint: str) -> Any:
    """The session of a command that joins the bus with ``options``; a wait for the router
    is said at once, with ``hint`` (what the user can do about it)."""
    from ma2k_bus.bus import open_session
    return open_session(options, on_wait=lambda: _say(
        args.command, f"waiting for the router at {_where(options)} ({hint})…"))


def _plan_and_report(args: argparse.Namespace, arm: Any, scenario: Any, options: PlanOptions, *,
                     spawned: bool) -> int:
    if args.distributed:
        from ma2k_bus.parent.run import DistributedOptions, plan_distributed
        dist = DistributedOptions(k3=args.k3, k4=args.k4, k5=args.k5, mode=args.mode, meeting=args.meet,
                                  meeting_rounds=args.meet_rounds, lag=args.lag,
                                  bus=_bus_options(args, connect_timeout_s=args.find_timeout), spawn=args.spawn,
                                  secure=args.secure,
                                  find_timeout_s=args.find_timeout, prefix=args.prefix,
                                  timeout_s=args.timeout or 60.0, notify=lambda line: _say("plan", line),
                                  **({"searchers_hint": "the searchers --spawn started are coming up"}
                                     if spawned else {}))
        result = plan_distributed(scenario, arm=arm, options=options, distributed=dist)
    elif args.bidirectional:
        from ma2k_bus.planner import plan_bidirectional
        result = plan_bidirectional(scenario, arm=arm, options=options, k3=args.k3, k4=args.k4, k5=args.k5,
                                    meeting=args.meet, meeting_rounds=args.meet_rounds, lag=args.lag)
    else:
        result = plan(scenario, arm=arm, options=options)
    if result.solved and not args.json:  # what was planned, before the arm moves
        s = result.stats
        ratio = lambda v: "–" if v is None else f"{v:.4f}"  # noqa: E731  (none when no node was generated)
        print(f"{scenario.name}: solved, {len(result.micro_steps)} micro-steps of amplitude "
              f"{result.config.step}; T = {s.nodes_generated} nodes generated, "
              f"{s.nodes_expanded} expanded, L = {s.path_length}, P = {ratio(s.penetration)}, "
              f"B = {ratio(s.branching_factor)}, {s.wall_time_s * 1000:.1f} ms"
              + _time_split(result), flush=True)
        print("  checked with the " + (f"whole-arm model (links and tool, padding {scenario.padding_mm:g} mm)"
                                       if scenario.collision == "whole-arm" else
                                       "wrist-centre model (the wrist centre only, as in the original work)"),
              flush=True)
        if "nodes_x" in result.extra:
            e = result.extra
            print(f"  bidirectional: nodes_x = {e['nodes_x']}, nodes_y = {e['nodes_y']}, "
                  f"{e.get('messages', 0)} batches" + (f", {e['bytes']} bytes" if "bytes" in e else ""),
                  flush=True)
    # the arm goes first: the sequential run that the speedup is measured against can wait
    code = _execute(args, result, spawned=spawned, scenario=scenario, arm=arm) if args.execute and result.solved else 0
    if (args.distributed or args.bidirectional) and result.solved and not args.no_speedup:
        from ma2k_bus.planner import speedup
        sequential = plan(scenario, arm=arm, options=options)
        if sequential.solved:
            t = sequential.stats.nodes_generated
            result.extra.update(sequential_nodes=t, speedup=speedup(t, result.extra["nodes_x"],
                                                                    result.extra["nodes_y"]))
            if not args.json and result.extra["speedup"] is not None:
                print(f"  speedup {result.extra['speedup']:.2f} over the sequential search on the same task "
                      f"(T = {t} nodes generated)")
    if args.json:
        print(json.dumps(result.to_json()))
    if args.json_out:
        Path(args.json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_out).write_text(json.dumps(result.to_json(), indent=1) + "\n")
    blind = _guide_blind(result)
    if not result.solved:
        print(f"ma2k plan: {result.status.value}: {result.reason}", file=sys.stderr)
        if blind:
            print(f"ma2k plan: {blind}", file=sys.stderr)
        return 1
    if blind and not args.json:
        print(f"  {blind}")
    if args.out:
        _write_sequence(result, arm.park_units, args.out)
    if args.plot:
        from ma2k_bus.plot import plot_plan
        plot_plan(result, scenario, arm, args.plot)
    if not args.json:
        for label, value in (("sequence", args.out), ("plot", args.plot), ("json", args.json_out)):
            if value:
                print(f"  {label}: {value}")
    return code


def _execute(args: argparse.Namespace, result: PlanResult, *, spawned: bool, scenario: Any, arm: Any) -> int:
    """Hand the plan to the robot daemon; print what happened. 0 when the arm arrived. The
    move from where the arm is to the plan's start is checked with the plan's own model
    first (a robot daemon may have no obstacles to check it against)."""
    import time as _time
    from ma2k_bus.planner import approach_problem
    approach = lambda here, start: approach_problem(scenario, arm, here, start)  # noqa: E731
    from ma2k_bus.bus import Presence
    from ma2k_bus.proto import keys
    from ma2k_bus.robotd.client import RobotLost, RobotRefused, execute, progress_bar
    hint = "the robot daemon --spawn started is coming up" if spawned else "start `ma2k robotd` there, or use --spawn"
    options = _bus_options(args, connect_timeout_s=args.find_timeout)
    try:
        bus = _join(args, options, hint="start `ma2k router` there, or use --spawn")
    except ConfigError as exc:  # no router: the plan is still written out
        print(f"ma2k plan: execution failed: {exc}", file=sys.stderr)
        return 2
    try:
        where = _where(options)
        token = keys.robot_token(args.robot_id, args.prefix)
        presence = Presence(bus, token)
        try:
            if not presence.wait(lambda alive: token in alive, timeout=0.3):
                _say("plan", f"waiting up to {args.find_timeout:g} s for a robot daemon for robot {args.robot_id} "
                             f"on {where} ({hint})…")
                if not presence.wait(lambda alive: token in alive, timeout=args.find_timeout):
                    print(f"ma2k plan: execution refused: no robot daemon for robot {args.robot_id} on {where} "
                          f"within {args.find_timeout:g} s (start `ma2k robotd --robot-id {args.robot_id}` "
                          "there, or use --spawn)", file=sys.stderr)
                    return 1
        finally:
            presence.close()
        session = f"exec-{int(_time.time() * 1000) % 10**9}"
        deadline = _time.monotonic() + args.find_timeout
        _say("plan", f"robot {args.robot_id}: moving to the start, then the {len(result.micro_steps)} micro-steps")
        while True:  # its token is up: its command queryable follows at once
            try:
                final = execute(bus, args.robot_id, result.micro_steps, session=session,
                                prefix=args.prefix, on_progress=None if args.json else progress_bar,
                                approach=approach)
                break
            except RobotLost as exc:
                print(f"\nma2k plan: execution failed: {exc}", file=sys.stderr)
                return 1
            except RobotRefused as exc:
                if "no robot daemon" not in str(exc) or _time.monotonic() > deadline:
                    print(f"ma2k plan: execution refused: {exc}", file=sys.stderr)
                    return 1
                _time.sleep(0.05)
    finally:
        bus.close()
    error = max(abs(p - t) for p, t in zip(final.positions, result.micro_steps[-1].tolist()))
    result.extra.update({"executed": final.state == "idle", "final_position_error_units": error,
                         "robot_fault": final.fault})
    if not args.json:
        print(f"\n  executed on robot {args.robot_id}: {final.state}, final position error "
              f"{error} units" + (f", fault: {final.fault}" if final.fault else ""))
    if final.state != "idle":
        print(f"ma2k plan: execution ended {final.state}: {final.fault}", file=sys.stderr)
        return 1
    return 0


def _time_split(result: PlanResult) -> str:
    """Where a plan's time went, for its summary line: its search (its tree and guide grid;
    a distributed plan's slower searcher's), the route and check after it, and the rest
    (the poses, the model, loading the kernel; for a distributed plan the exchange too)."""
    extra = result.extra
    search = extra.get("search_s")
    split = extra.get("time_split")
    if search is None and split:
        search = max(side["search_s"] for side in split.values())
    if search is None or "finish_s" not in extra:
        return ""
    rest = max(0.0, result.stats.wall_time_s - search - extra["finish_s"])
    return (f" (search {search * 1000:.1f} ms, route and check {extra['finish_s'] * 1000:.1f} ms, "
            f"the rest {rest * 1000:.1f} ms)")


def _hosts_study() -> dict[str, Any]:
    """bench report's rows across hosts (network namespaces) beside the same plans on
    loopback, or why there are none."""
    from ma2k_bus.studies import bench
    from ma2k_bus.studies.netns import problem
    why = problem()
    if why is not None:
        return {"hosts_problem": why}
    settings = dict(scenarios=("three-obstacles", "shelf-bays"), heuristics=("C",), meetings=("best",), lags=(4,),
                    k5s=(4, 100))
    return {"hosts_rows": bench.distributed(repeats=2, **settings) + bench.distributed_hosts(repeats=2, **settings)}


def _emit(rows: list[dict[str, Any]], as_json: bool, table: Any) -> int:
    """Print benchmark rows: one JSON object per line, or ``table(rows)``."""
    if as_json:
        for row in rows:
            print(json.dumps(row))
    else:
        print(table(rows))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from ma2k_bus.studies import bench
    _positive(args, "seeds", "repeats")
    if args.vs and args.which:
        raise ConfigError(f"--vs ompl is a benchmark of its own: give it or {args.which}, not both")
    if not args.vs and (args.seeds is not None or args.vs_json):
        raise ConfigError("--seeds and --json before a benchmark's name are options of --vs ompl "
                          "(a benchmark's own --json comes after its name)")
    if args.vs == "ompl":
        return _emit(bench.vs_ompl(seeds=10 if args.seeds is None else args.seeds), args.vs_json,
                     bench.format_vs_ompl)
    if args.which is None:
        print("ma2k bench: say which benchmark (sequential, guide, memory, kernel, wholearm, meeting, distributed, bus, "
              "controller, report) "
              "or --vs ompl", file=sys.stderr)
        return 2
    if args.which == "sequential":
        return _emit(bench.sequential(scenarios=tuple(args.scenario or SHIPPED), repeats=args.repeats),
                     args.json, bench.format_sequential)
    if args.which == "controller":
        return _emit(bench.controller(), args.json, lambda rows: "\n".join(
            "  ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in row.items())
            for row in rows))
    if args.which == "bus":  # without --connect or --config, a router embedded here
        _bus_options(args)  # the prefix is judged before anything starts
        if args.listen:
            print("ma2k bench bus: the probes only connect (--connect or --config), they do not listen",
                  file=sys.stderr)
            return 2
        return _emit(bench.bus(rounds=args.rounds, nodes=args.nodes, connect=tuple(args.connect or ()),
                               config_file=args.config, prefix=args.prefix, secure=args.secure,
                               direct=args.direct),
                     args.json, bench.format_bus)
    if args.which == "wholearm":
        if args.wholearm_seeds < 1:
            raise ConfigError(f"--seeds must be at least 1, not {args.wholearm_seeds}")
        costs = bench.wholearm(seeds=args.wholearm_seeds)
        print(json.dumps(costs) if args.json else bench.format_wholearm(costs))
        return 0
    if args.which == "kernel":
        costs = bench.kernel(compile_run=not args.no_compile)
        print(json.dumps(costs) if args.json else bench.format_kernel(costs))
        return 0
    if args.which == "guide":
        return _emit(bench.guide(scenarios=tuple(args.scenario or SHIPPED)), args.json, bench.format_guide)
    if args.which == "meeting":
        return _emit(bench.meeting(scenarios=tuple(args.scenario or SHIPPED)), args.json, bench.format_meeting)
    if args.which == "distributed" and args.pool:
        return _emit(bench.pool(), args.json, bench.format_pool)
    if args.which == "distributed":
        try:
            lists = dict(heuristics=_choices(args.heuristic, "--heuristic", ("A", "B", "C")),
                         meetings=_choices(args.meet, "--meet", ("best", "first")),
                         modes=_choices(args.mode, "--mode", ("lockstep", "free")),
                         lags=tuple(_int_list(args.lag, "--lag", 1, 64)), k5s=tuple(_int_list(args.k5, "--k5", 1, 100)))
        except ConfigError as exc:
            print(f"ma2k bench: {exc}", file=sys.stderr)
            return 2
        if args.hosts:
            if args.connect or args.in_process_only:
                print("ma2k bench: --hosts makes its own hosts and router: no --connect or --in-process-only with it",
                      file=sys.stderr)
                return 2
            # what was given on the command line; the rest takes the hosts study's own defaults
            defaults = {"heuristics": ("heuristic", "A,B,C"), "meetings": ("meet", "best,first"),
                        "modes": ("mode", "lockstep,free"), "lags": ("lag", "1"), "k5s": ("k5", "4")}
            given = {k: v for k, v in lists.items() if getattr(args, defaults[k][0]) != defaults[k][1]}
            try:
                rows = bench.distributed_hosts(scenarios=tuple(args.scenario or ("three-obstacles",)),
                                               repeats=max(args.repeats, 1), **given)
            except ConfigError as exc:
                print(f"ma2k bench: {exc}", file=sys.stderr)
                return 2
            return _emit(rows, args.json, bench.format_distributed)
        if args.prefix is not None and args.connect is None:
            print("ma2k bench: --prefix names the searchers behind --connect: give --connect too", file=sys.stderr)
            return 2
        if args.connect is not None:
            from ma2k_bus.bus import BusOptions
            try:
                BusOptions(connect=(args.connect,))  # a malformed endpoint: now, not after the in-process rows
            except ConfigError as exc:
                print(f"ma2k bench: {exc}", file=sys.stderr)
                return 2
        return _emit(bench.distributed(scenarios=tuple(args.scenario or SHIPPED),
                                       processes=not args.in_process_only, repeats=args.repeats,
                                       connect=args.connect, prefix=(args.prefix or "ma2k") if args.connect else "bench",
                                       **lists),
                     args.json, bench.format_distributed)
    if args.which == "report":
        rows = bench.sequential()
        proc = subprocess.run([sys.executable, "-m", "ma2k_bus.cli", "bench", "memory", "--in-process",
                               "--json", "--nodes", str(args.nodes)], check=True,
                              capture_output=True, text=True)
        command = "ma2k bench report" + (f" --nodes {args.nodes}" if args.nodes != 1_000_000 else "")
        text = bench.report(memory_row=json.loads(proc.stdout), rows=rows, command=command,
                            distributed_rows=bench.distributed(repeats=2),
                            lag_rows=bench.distributed(scenarios=("three-obstacles",), heuristics=("B",),
                                                       modes=("lockstep",), meetings=("best",), lags=(1, 2, 4, 8),
                                                       k5s=(2, 4, 8), in_process=False, repeats=2),
                            meeting_rows=bench.meeting(),
                            pool_rows=bench.pool(),
                            controller_rows=bench.controller(),
                            bus_rows=bench.bus() + bench.bus(direct=True) + bench.bus(nodes=100)
                            + bench.bus(nodes=100, direct=True),
                            kernel_costs=bench.kernel(), wholearm_costs=bench.wholearm(),
                            guide_rows=bench.guide(),
                            time_rows=bench.distributed(heuristics=("B",), meetings=("best",), modes=("lockstep",),
                                                        lags=(4,), repeats=3),
                            **_hosts_study())
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
        print(text)
        return 0
    if not args.in_process:  # measure in a fresh process so the peak is the search's alone
        cmd = [sys.executable, "-m", "ma2k_bus.cli", "bench", "memory", "--in-process",
               "--nodes", str(args.nodes)] + (["--json"] if args.json else [])
        return subprocess.run(cmd, check=False).returncode
    row: dict[str, Any] = bench.memory(nodes=args.nodes)
    if args.json:
        print(json.dumps(row))
    else:
        for key, value in row.items():
            print(f"{key:26} {value:.1f}" if isinstance(value, float) else f"{key:26} {value}")
    return 0


class _Stopper:
    """SIGINT and SIGTERM, from construction on, end :meth:`wait` (at once when one came
    before it); with ``stdin_eof`` so does the end of standard input.

    The waiting is the main thread's own: a ``select`` on standard input and on the signals'
    wake-up pipe. A helper thread reading ``sys.stdin`` would hold the stdin buffer's lock
    while it waits; at interpreter shutdown, closing ``sys.stdin`` waits a second for that
    lock and then aborts the process with "Fatal Python error: _enter_buffered_busy".
    """

    def __init__(self) -> None:
        import os
        import signal
        self._stopped = False
        self._r, self._w = os.pipe()
        for fd in (self._r, self._w):
            os.set_blocking(fd, False)
        signal.set_wakeup_fd(self._w)  # a signal's number is written here, ending a select
        for sig in (signal.SIGINT, signal.SIGTERM):  # and, after the wait, ignored while stopping
            signal.signal(sig, self._on_signal)

    def _on_signal(self, *_: object) -> None:
        self._stopped = True

    def wait(self, *, stdin_eof: bool = False, timeout: float | None = None) -> None:
        """Until a stop (or ``timeout`` seconds, when given)."""
        import os
        import select
        import time
        end = None if timeout is None else time.monotonic() + timeout
        watched = [self._r]
        if stdin_eof:
            try:
                watched.append(sys.stdin.fileno())
            except (AttributeError, OSError, ValueError):  # no standard input: its end is now
                return
        while not self._stopped:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                return
            ready, _, _ = select.select(watched, [], [], left)
            if self._r in ready:
                os.read(self._r, 512)
            if len(watched) > 1 and watched[1] in ready:
                try:
                    if not os.read(watched[1], 4096):
                        return
                except OSError:
                    return


def cmd_searcher(args: argparse.Namespace) -> int:
    import logging
    import threading
    from ma2k_bus.search.compiled import kernel
    from ma2k_bus.searcher.service import SearcherService
    logging.basicConfig(level=getattr(logging, args.log_level), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    bus = _join(args, _bus_options(args), hint="start `ma2k router` there")
    stopper = _Stopper()  # before the token: a stop that comes as soon as it is seen is kept
    # load (or compile) the kernel while the service starts, not in the first plan; in a
    # thread, after joining the bus, so that neither joining nor watching the parent waits
    threading.Thread(target=kernel, name="kernel-load", daemon=True).start()
    try:
        with SearcherService(bus, searcher_id=args.id, prefix=args.prefix) as service:
            logging.getLogger("ma2k.searcher").info("searcher %s up", service.id)
            stopper.wait(stdin_eof=args.exit_with_parent)
    finally:
        bus.close()
    return 0


def cmd_router(args: argparse.Namespace) -> int:
    from ma2k_bus.bus import DEFAULT_ENDPOINT, open_session
    if not args.listen and not args.config and not args.secure:
        args.listen = [DEFAULT_ENDPOINT]
    options = _bus_options(args, mode="router", default_connect=False)
    bus = open_session(options)
    stopper = _Stopper()
    where = ", ".join(options.listen or ["(from the config)"])
    print(f"ma2k router listening on {where}" + (f" (secure profile, {args.secure})" if args.secure else ""),
          flush=True)
    try:
        stopper.wait()
    finally:
        bus.close()
    return 0


def cmd_robotd(args: argparse.Namespace) -> int:
    import logging
    from ma2k_bus.robotd.controller import RealClock, SimulatedController
    from ma2k_bus.robotd.daemon import RobotDaemon
    from ma2k_bus.robotd.safety import Limits
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    arm = load_arm(args.arm)
    try:
        limits = Limits.of(arm, max_command_s=args.max_command_s)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    motion_free = None
    if args.scenario:
        from ma2k_bus.planner import motion_check
        motion_free = motion_check(load_scenario(args.scenario), arm)
    clock = RealClock()
    sim = SimulatedController(arm=arm, clock=clock)
    sim.start()
    options = _bus_options(args)
    bus = _join(args, options, hint="start `ma2k router` there")
    hold_bus = None
    stopper = _Stopper()
    try:
        from ma2k_bus.bus import open_session
        hold_bus = open_session(options)  # hold and stop on a link of their own
        with RobotDaemon(bus, robot_id=args.robot_id, link=sim, clock=clock, limits=limits,
                         prefix=args.prefix, park=arm.park_units, motion_free=motion_free, hold_bus=hold_bus):
            logging.getLogger("ma2k.robotd").info("robot daemon %s up (simulated controller)", args.robot_id)
            stopper.wait(stdin_eof=args.exit_with_parent)
    finally:
        if hold_bus is not None:
            hold_bus.close()
        bus.close()
        sim.close()
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import time
    from ma2k_bus.outputs import check_writable
    from ma2k_bus.bus.record import Recorder, session_keys
    _positive(args, "duration")
    end = None if args.duration is None else time.monotonic() + args.duration  # the wait for the router too
    key_expr = session_keys(args.session, args.prefix)  # a bad session id or path is reported
    check_writable(args.out, "recording")               # before waiting for the bus
    options = _bus_options(args, connect_timeout_s=args.duration)  # a bad configuration is said as such
    try:
        bus = _join(args, options, hint="start `ma2k router` there")
    except ConfigError as exc:
        if args.duration is None:
            raise
        raise ConfigError(f"nothing recorded in the {args.duration:g} s of --duration: {exc}") from None
    stopper = _Stopper()
    try:
        rec = Recorder(bus, args.out, key_expr=key_expr)
        print(f"ma2k record: recording {key_expr} to {args.out}", flush=True)
        try:
            stopper.wait(timeout=None if end is None else max(0.0, end - time.monotonic()))
        finally:
            rec.close()
        print(f"ma2k record: {rec.count} samples", flush=True)
    finally:
        bus.close()
    return 0


def cmd_certs(args: argparse.Namespace) -> int:
    from ma2k_bus.bus import credentials, secure
    from ma2k_bus.proto import keys
    keys.everything(args.prefix)
    hosts = args.host or list(credentials.DEFAULT_HOSTS)
    written = secure.write_profile(args.out, hosts=hosts, days=args.days, force=args.force, prefix=args.prefix)
    print(f"ma2k certs: wrote {len(written)} files in {args.out}: ca.pem, a key (owner-only) and a certificate "
          f"for each of {', '.join(credentials.ROLES)}, and each role's Zenoh configuration\n"
          f"  valid for {args.days} days; the router's certificate for {', '.join(hosts)}\n"
          f"  copy to each host ca.pem and its role's .pem and .key; start each process with --secure DIR")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from ma2k_bus.bus.record import check, replay, replayed_keys
    _positive(args, "speed")
    check(args.file)  # a broken recording is reported before the bus is joined
    if args.secure:  # each key published by the role that owns it, with its credentials
        from ma2k_bus.bus import secure
        from ma2k_bus.proto import keys
        keys.everything(args.prefix)  # the prefix and the endpoints, judged first
        secure.check_endpoints(args.connect or (), "--connect")
        bus: Any = secure.RoleSessions(args.secure, replayed_keys(args.file, args.keys), prefix=args.prefix,
                                       connect=args.connect or (), config_file=args.config, connect_timeout_s=10.0)
    else:
        bus = _join(args, _bus_options(args, connect_timeout_s=10.0), hint="start `ma2k router` there")
    try:
        n = replay(bus, args.file, speed=None if args.fast else args.speed, key_filter=args.keys)
    finally:
        bus.close()
    print(f"ma2k replay: {n} samples published", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.command in ("searcher", "router", "robotd"):  # long-running: bounded after a flood
        from ma2k_bus.bus.session import return_large_blocks
        return_large_blocks()
    try:
        if args.command == "plan":
            return cmd_plan(args)
        if args.command == "bench":
            return cmd_bench(args)
        if args.command == "searcher":
            return cmd_searcher(args)
        if args.command == "results":
            from ma2k_bus.outputs import check_folder
            from ma2k_bus.studies.results import needs, write_results
            needs()  # before the folder is made
            check_folder(results_folder(args), "the results")
            print(write_results(results_folder(args), quick=args.quick,
                                command="ma2k results" + (" --quick" if args.quick else "")))
            return 0
        if args.command == "sweep":
            from ma2k_bus.outputs import check_folder
            from ma2k_bus.studies.sweep import QUICK, Grid, needs, sweep
            needs()
            load_scenario(args.scenario)  # a bad name is reported before the folder is made
            check_folder(args.out, "the studies")
            for path in sweep(args.out, scenario=args.scenario, grid=QUICK if args.quick else Grid()).values():
                print(path)
            return 0
        if args.command == "router":
            return cmd_router(args)
        if args.command == "record":
            return cmd_record(args)
        if args.command == "robotd":
            return cmd_robotd(args)
        if args.command == "replay":
            return cmd_replay(args)
        if args.command == "certs":
            return cmd_certs(args)
        for name in SHIPPED:
            sc = load_scenario(name)
            print(f"{name:18} {sc.collision:13} {sc.distance:9} {sc.description}")
        return 0
    except Ma2kError as exc:
        print(f"ma2k {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C: what was started is stopped on the way out
        print(f"ma2k {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # the file system or the network refused: say what, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"ma2k {args.command}: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
