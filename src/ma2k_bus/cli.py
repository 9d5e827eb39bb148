"""The ``ma2k`` command: a thin layer that parses arguments and calls the library.

Exit status: 0 success, 1 a plan that did not solve (reason on stderr), 2 bad usage or
configuration (reason on stderr).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from ma2k_bus.arm.model import load_arm
from ma2k_bus.errors import ConfigError, Ma2kError
from ma2k_bus.planner import HEURISTICS, PlanOptions, PlanResult, plan
from ma2k_bus.world.scenario import SHIPPED, load_scenario


def _add_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="plan a collision-free continuous-path step")
    p.add_argument("--scenario", required=True, help=f"a shipped name ({', '.join(SHIPPED)}) or a file")
    p.add_argument("--arm", help="arm model TOML file (default: the shipped MA2000 model)")
    p.add_argument("--heuristic", choices=sorted(HEURISTICS), help="the seed's K1/K2 pairs A, B, C")
    p.add_argument("--k1", type=float, help="weight of the deviation term (default: scenario's)")
    p.add_argument("--k2", type=float, help="weight of the distance term (default: scenario's)")
    p.add_argument("--step", type=int, help="micro-step amplitude, units (default: scenario's)")
    p.add_argument("--triad", choices=("variable", "fixed"), default="variable")
    p.add_argument("--repeat-tol", type=int, help="repeat tolerance, units (default: step - 1)")
    p.add_argument("--max-nodes", type=int, default=1_000_000, help="limit on nodes generated")
    p.add_argument("--timeout", type=float, help="limit on planning time, seconds")
    p.add_argument("--no-shortcut", dest="shortcut", action="store_false",
                   help="follow the search's nodes (the seed's micro-steps) instead of the shortcut route")
    p.add_argument("--out", help="write the plan as a sequence file (.ma2kseq)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--json-out", help="also write that JSON object to this file")
    p.add_argument("--plot", help="draw the seed's figure 6.6 for the plan (PNG/SVG/PDF)")
    b = p.add_argument_group("bidirectional search")
    b.add_argument("--bidirectional", action="store_true",
                   help="both searchers in this process, lockstep (the distributed run's reference)")
    b.add_argument("--distributed", action="store_true", help="two searcher processes over Zenoh")
    b.add_argument("--spawn", action="store_true",
                   help="with --distributed: run an embedded router and two searchers, then stop them")
    b.add_argument("--mode", choices=("lockstep", "free"), default="lockstep")
    b.add_argument("--k3", type=float, default=1.0, help="weight of the distance to the other tree")
    b.add_argument("--k4", type=float, default=100.0, help="weight of the other tree's g")
    b.add_argument("--k5", type=int, default=4, help="expansions between exchanges")
    b.add_argument("--find-timeout", type=float, default=10.0, help="seconds to wait for searchers")
    b.add_argument("--execute", action="store_true",
                   help="hand the micro-steps to the robot daemon and report the final position error")
    b.add_argument("--robot-id", default="ma2000", help="the robot daemon to execute on")
    b.add_argument("--no-speedup", action="store_true",
                   help="skip the sequential run that the speedup in the stats is measured against")
    _add_bus(p)


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks")
    p.add_argument("--vs", choices=("ompl",), help="compare with OMPL's RRTConnect (needs the ompl extra)")
    p.add_argument("--seeds", type=int, default=10, help="with --vs ompl: OMPL runs per scenario")
    p.add_argument("--json", action="store_true", help="with --vs ompl: one JSON object per line")
    which = p.add_subparsers(dest="which")
    s = which.add_parser("sequential", help="scenarios × heuristics A/B/C, and the repeat tolerance")
    s.add_argument("--json", action="store_true", help="one JSON object per line")
    s.add_argument("--scenario", action="append", help="limit to these scenarios")
    s.add_argument("--repeats", type=int, default=3, help="runs per row; the fastest is kept")
    d = which.add_parser("distributed", help="the parallel experiment: scenarios × A/B/C × mode × placement")
    d.add_argument("--json", action="store_true", help="one JSON object per line")
    d.add_argument("--scenario", action="append", help="limit to these scenarios")
    d.add_argument("--in-process-only", action="store_true", help="skip the runs over Zenoh")
    d.add_argument("--repeats", type=int, default=1, help="runs per row; the fastest is kept")
    b = which.add_parser("bus", help="one lockstep round over the bus, without the search")
    b.add_argument("--json", action="store_true", help="one JSON object per line")
    b.add_argument("--rounds", type=int, default=1000, help="lockstep rounds to time")
    b.add_argument("--nodes", type=int, default=6, help="nodes per batch")
    _add_bus(b)
    c = which.add_parser("controller", help="the controller simulator: ticks/s and tracking error")
    c.add_argument("--json", action="store_true")
    r = which.add_parser("report", help="run both benchmarks and write docs/BENCHMARKS.md")
    r.add_argument("--out", default="docs/BENCHMARKS.md")
    r.add_argument("--nodes", type=int, default=1_000_000, help="node limit of the memory run")
    m = which.add_parser("memory", help="peak memory per node on a search driven to N nodes")
    m.add_argument("--nodes", type=int, default=1_000_000)
    m.add_argument("--json", action="store_true")
    m.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)


def _add_parent_watch(p: argparse.ArgumentParser) -> None:
    # for the processes `plan --spawn` starts: stop when standard input reaches its end, as
    # it does when that parent is gone, however it went (even killed outright)
    p.add_argument("--exit-with-parent", action="store_true", help=argparse.SUPPRESS)


def _add_bus(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("bus")
    g.add_argument("--connect", action="append", help="Zenoh endpoint to connect to (repeatable)")
    g.add_argument("--listen", action="append", help="Zenoh endpoint to listen on (repeatable)")
    g.add_argument("--config", help="a Zenoh json5 configuration file")
    g.add_argument("--prefix", default="ma2k", help="key prefix shared by the system's processes")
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
    ap = argparse.ArgumentParser(prog="ma2k", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    _add_plan(sub)
    _add_bench(sub)
    sub.add_parser("scenarios", help="list the shipped scenarios")
    sw = sub.add_parser("sweep", help="the seed's parameter studies: CSV and PNG figures")
    sw.add_argument("--out", default="out/sweep", help="folder for the CSV and PNG files")
    sw.add_argument("--scenario", default="one-wall")
    sw.add_argument("--quick", action="store_true", help="a small grid (a smoke run)")
    res = sub.add_parser("results", help="run the studies and the OMPL comparison, write docs/RESULTS.md")
    res.add_argument("--docs", default="docs", help="where RESULTS.md and results/ go")
    res.add_argument("--quick", action="store_true", help="small grids and few seeds (a smoke run)")
    srch = sub.add_parser("searcher", help="run a searcher process on the bus until stopped")
    srch.add_argument("--id", help="searcher id (default: a random one)")
    srch.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))
    _add_parent_watch(srch)
    _add_bus(srch)
    rt = sub.add_parser("router", help="run a Zenoh router (the bus) until stopped")
    _add_bus(rt)
    rd = sub.add_parser("robotd", help="run the robot daemon (owns one controller) until stopped")
    rd.add_argument("--robot-id", default="ma2000")
    rd.add_argument("--arm", help="arm model TOML file")
    rd.add_argument("--scenario", help="re-check every motion against this scenario's obstacles")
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
    rep.add_argument("file")
    pace = rep.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=float, default=1.0, help="pacing factor (2 = twice as fast)")
    pace.add_argument("--fast", action="store_true", help="as fast as possible")
    rep.add_argument("--keys", help="replay only samples whose key matches this key expression")
    _add_bus(rep)
    return ap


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
    arm = load_arm(args.arm)
    scenario = load_scenario(args.scenario)
    for what, path in (("the sequence", args.out), ("the JSON", args.json_out), ("the plot", args.plot)):
        if path:  # before the plan (and the arm's motion) rather than after it
            check_writable(path, what)
    k1, k2 = HEURISTICS[args.heuristic] if args.heuristic else (args.k1, args.k2)
    options = PlanOptions(k1=k1 if args.k1 is None else args.k1, k2=k2 if args.k2 is None else args.k2,
                          step=args.step, triad=args.triad, repeat_tolerance=args.repeat_tol,
                          max_nodes=args.max_nodes, timeout_s=args.timeout, shortcut=args.shortcut)
    spawned = None
    if args.spawn and args.execute:  # one embedded bus for the plan and its execution
        from ma2k_bus.parent.run import Spawned
        spawned = Spawned(args.prefix, robot=args.robot_id, secure=args.secure)
        args.connect, args.spawn = [spawned.endpoint], False
    try:
        return _plan_and_report(args, arm, scenario, options)
    finally:
        if spawned is not None:
            spawned.close()


def _plan_and_report(args: argparse.Namespace, arm: Any, scenario: Any, options: PlanOptions) -> int:
    if args.distributed:
        from ma2k_bus.parent.run import DistributedOptions, plan_distributed
        dist = DistributedOptions(k3=args.k3, k4=args.k4, k5=args.k5, mode=args.mode,
                                  bus=_bus_options(args, connect_timeout_s=args.find_timeout), spawn=args.spawn,
                                  secure=args.secure,
                                  find_timeout_s=args.find_timeout, prefix=args.prefix,
                                  timeout_s=args.timeout or 60.0,
                                  notify=lambda line: print(f"ma2k plan: {line}", file=sys.stderr))
        result = plan_distributed(scenario, options=options, distributed=dist)
    elif args.bidirectional:
        from ma2k_bus.planner import plan_bidirectional
        result = plan_bidirectional(scenario, arm=arm, options=options, k3=args.k3, k4=args.k4, k5=args.k5)
    else:
        result = plan(scenario, arm=arm, options=options)
    # the arm goes first: the sequential run that the speedup is measured against can wait
    code = _execute(args, result) if args.execute and result.solved else 0
    if (args.distributed or args.bidirectional) and result.solved and not args.no_speedup:
        from ma2k_bus.planner import speedup
        sequential = plan(scenario, arm=arm, options=options)
        if sequential.solved:
            t = sequential.stats.nodes_generated
            result.extra.update(sequential_nodes=t, speedup=speedup(t, result.extra["nodes_x"],
                                                                    result.extra["nodes_y"]))
    if args.json:
        print(json.dumps(result.to_json()))
    if args.json_out:
        Path(args.json_out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json_out).write_text(json.dumps(result.to_json(), indent=1) + "\n")
    if not result.solved:
        print(f"ma2k plan: {result.status.value}: {result.reason}", file=sys.stderr)
        return 1
    if args.out:
        _write_sequence(result, arm.park_units, args.out)
    if args.plot:
        from ma2k_bus.plot import plot_plan
        plot_plan(result, scenario, arm, args.plot)
    if code:
        return code
    if not args.json:
        s = result.stats
        ratio = lambda v: "–" if v is None else f"{v:.4f}"  # noqa: E731  (none when no node was generated)
        print(f"{scenario.name}: solved, {len(result.micro_steps)} micro-steps of amplitude "
              f"{result.config.step}; T = {s.nodes_generated} nodes generated, "
              f"{s.nodes_expanded} expanded, L = {s.path_length}, P = {ratio(s.penetration)}, "
              f"B = {ratio(s.branching_factor)}, {s.wall_time_s * 1000:.1f} ms")
        if "nodes_x" in result.extra:
            e = result.extra
            speed = f", speedup {e['speedup']:.2f}" if e.get("speedup") is not None else ""
            print(f"  bidirectional: nodes_x = {e['nodes_x']}, nodes_y = {e['nodes_y']}{speed}, "
                  f"{e.get('messages', 0)} batches" + (f", {e['bytes']} bytes" if "bytes" in e else ""))
        for label, value in (("sequence", args.out), ("plot", args.plot), ("json", args.json_out)):
            if value:
                print(f"  {label}: {value}")
    return 0


def _execute(args: argparse.Namespace, result: PlanResult) -> int:
    """Hand the plan to the robot daemon; print what happened. 0 when the arm arrived."""
    import time as _time
    from ma2k_bus.bus import open_session
    from ma2k_bus.robotd.client import RobotLost, RobotRefused, execute, progress_bar
    bus = open_session(_bus_options(args, connect_timeout_s=args.find_timeout))
    try:
        session = f"exec-{int(_time.time() * 1000) % 10**9}"
        deadline = _time.monotonic() + args.find_timeout
        while True:  # the daemon may still be starting: ask again until it answers
            try:
                final = execute(bus, args.robot_id, result.micro_steps, session=session,
                                prefix=args.prefix, on_progress=None if args.json else progress_bar)
                break
            except RobotLost as exc:
                print(f"\nma2k plan: execution failed: {exc}", file=sys.stderr)
                return 1
            except RobotRefused as exc:
                if "no robot daemon" not in str(exc) or _time.monotonic() > deadline:
                    print(f"ma2k plan: execution refused: {exc}", file=sys.stderr)
                    return 1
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
    if args.vs == "ompl":
        return _emit(bench.vs_ompl(seeds=args.seeds), args.json, bench.format_vs_ompl)
    if args.which is None:
        print("ma2k bench: say which benchmark (sequential, memory, distributed, bus, controller, report) "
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
                               config_file=args.config, prefix=args.prefix, secure=args.secure),
                     args.json, bench.format_bus)
    if args.which == "distributed":
        return _emit(bench.distributed(scenarios=tuple(args.scenario or SHIPPED),
                                       processes=not args.in_process_only, repeats=args.repeats),
                     args.json, bench.format_distributed)
    if args.which == "report":
        rows = bench.sequential()
        proc = subprocess.run([sys.executable, "-m", "ma2k_bus.cli", "bench", "memory", "--in-process",
                               "--json", "--nodes", str(args.nodes)], check=True,
                              capture_output=True, text=True)
        command = "ma2k bench report" + (f" --nodes {args.nodes}" if args.nodes != 1_000_000 else "")
        text = bench.report(memory_row=json.loads(proc.stdout), rows=rows, command=command,
                            distributed_rows=bench.distributed(repeats=2),
                            controller_rows=bench.controller(), bus_rows=bench.bus())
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


def _until_signalled(*, stdin_eof: bool = False) -> None:
    """Block until SIGINT or SIGTERM, or with ``stdin_eof`` until standard input ends."""
    import signal
    import threading
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if stdin_eof:
        def watch() -> None:
            try:
                while sys.stdin.buffer.read(4096):
                    pass
            except (OSError, ValueError):
                pass
            stop.set()
        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    while not stop.wait(0.5):
        pass


def cmd_searcher(args: argparse.Namespace) -> int:
    import logging
    from ma2k_bus.bus import open_session
    from ma2k_bus.searcher.service import SearcherService
    logging.basicConfig(level=getattr(logging, args.log_level), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    bus = open_session(_bus_options(args))
    try:
        with SearcherService(bus, searcher_id=args.id, prefix=args.prefix) as service:
            logging.getLogger("ma2k.searcher").info("searcher %s up", service.id)
            _until_signalled(stdin_eof=args.exit_with_parent)
    finally:
        bus.close()
    return 0


def cmd_router(args: argparse.Namespace) -> int:
    from ma2k_bus.bus import DEFAULT_ENDPOINT, open_session
    if not args.listen and not args.config and not args.secure:
        args.listen = [DEFAULT_ENDPOINT]
    options = _bus_options(args, mode="router", default_connect=False)
    bus = open_session(options)
    where = ", ".join(options.listen or ["(from the config)"])
    print(f"ma2k router listening on {where}" + (f" (secure profile, {args.secure})" if args.secure else ""),
          flush=True)
    try:
        _until_signalled()
    finally:
        bus.close()
    return 0


def cmd_robotd(args: argparse.Namespace) -> int:
    import logging
    from ma2k_bus.bus import open_session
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
        from ma2k_bus.world import CertifiedMotionValidator, WristCentreModel
        motion_free = CertifiedMotionValidator(WristCentreModel(arm, load_scenario(args.scenario).world)).free
    clock = RealClock()
    sim = SimulatedController(arm=arm, clock=clock)
    sim.start()
    bus = open_session(_bus_options(args))
    try:
        with RobotDaemon(bus, robot_id=args.robot_id, link=sim, clock=clock, limits=limits,
                         prefix=args.prefix, park=arm.park_units, motion_free=motion_free):
            logging.getLogger("ma2k.robotd").info("robot daemon %s up (simulated controller)", args.robot_id)
            _until_signalled(stdin_eof=args.exit_with_parent)
    finally:
        bus.close()
        sim.close()
    return 0


def cmd_record(args: argparse.Namespace) -> int:
    import threading
    from ma2k_bus.bus import open_session
    from ma2k_bus.outputs import check_writable
    from ma2k_bus.bus.record import Recorder, session_keys
    key_expr = session_keys(args.session, args.prefix)  # a bad session id or path is reported
    check_writable(args.out, "recording")               # before waiting for the bus
    bus = open_session(_bus_options(args))
    try:
        rec = Recorder(bus, args.out, key_expr=key_expr)
        print(f"ma2k record: recording {key_expr} to {args.out}", flush=True)
        try:
            if args.duration is not None:
                threading.Event().wait(args.duration)
            else:
                _until_signalled()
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
    from ma2k_bus.bus import open_session
    from ma2k_bus.bus.record import check, replay, replayed_keys
    check(args.file)  # a broken recording is reported before the bus is joined
    if args.secure:  # each key published by the role that owns it, with its credentials
        from ma2k_bus.bus import secure
        from ma2k_bus.proto import keys
        keys.everything(args.prefix)  # the prefix and the endpoints, judged first
        secure.check_endpoints(args.connect or (), "--connect")
        bus: Any = secure.RoleSessions(args.secure, replayed_keys(args.file, args.keys), prefix=args.prefix,
                                       connect=args.connect or (), config_file=args.config, connect_timeout_s=10.0)
    else:
        bus = open_session(_bus_options(args, connect_timeout_s=10.0))
    try:
        n = replay(bus, args.file, speed=None if args.fast else args.speed, key_filter=args.keys)
    finally:
        bus.close()
    print(f"ma2k replay: {n} samples published", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == "plan":
            return cmd_plan(args)
        if args.command == "bench":
            return cmd_bench(args)
        if args.command == "searcher":
            return cmd_searcher(args)
        if args.command == "results":
            from ma2k_bus.outputs import check_folder
            from ma2k_bus.studies.results import write_results
            check_folder(args.docs, "the results")
            print(write_results(args.docs, quick=args.quick,
                                command="ma2k results" + (" --quick" if args.quick else "")))
            return 0
        if args.command == "sweep":
            from ma2k_bus.outputs import check_folder
            from ma2k_bus.studies.sweep import QUICK, Grid, sweep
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
            print(f"{name:18} {load_scenario(name).description}")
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
