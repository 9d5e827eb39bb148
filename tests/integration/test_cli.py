"""The ``ma2k`` command, run as a real subprocess.

Exit status (cli.py): 0 success, 1 a plan that did not solve (reason on stderr), 2 bad usage
or configuration (reason on stderr).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

from ma2k_bus import cli
from ma2k_bus.arm.model import load_arm
from ma2k_bus.sequence import read_sequence
from ma2k_bus.world.scenario import SHIPPED

STATS_KEYS = {"nodes_generated", "nodes_expanded", "path_length", "cost", "penetration",
              "branching_factor", "wall_time_s"}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SCRIPT = Path(sys.executable).with_name("ma2k")


def ma2k(*args: str, cwd: Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ma2k_bus.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout)


def one_json(stdout: str) -> dict:
    lines = [line for line in stdout.splitlines() if line.strip()]
    assert len(lines) == 1, stdout
    return json.loads(lines[0])


def one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr
    return lines[0]


def shipped_text(name: str) -> str:
    return resources.files("ma2k_bus.world").joinpath("data", f"{name}.toml").read_text()


# --- a plan, once ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def plain_json() -> dict:
    p = ma2k("plan", "--scenario", "one-wall", "--json")
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    return one_json(p.stdout)


@pytest.fixture(scope="module")
def with_files(tmp_path_factory) -> tuple[dict, Path, Path]:
    d = tmp_path_factory.mktemp("plan")
    seq, png = d / "tmp" / "x.ma2kseq", d / "tmp" / "x.png"  # tmp/ does not exist yet
    p = ma2k("plan", "--scenario", "one-wall", "--json", "--out", str(seq), "--plot", str(png))
    assert p.returncode == 0, p.stderr
    return one_json(p.stdout), seq, png


def test_plan_json(plain_json):
    d = plain_json
    assert d["status"] == "solved"
    assert d["step"] == 7
    assert d["scenario"] == "one-wall"
    ms = d["micro_steps"]
    assert len(ms) >= 2
    assert all(isinstance(r, list) and len(r) == 6 and all(isinstance(v, int) for v in r) for r in ms)
    assert all(0 <= v <= 999 for r in ms for v in r)
    assert all(max(abs(a - b) for a, b in zip(r0, r1)) <= 7 for r0, r1 in zip(ms, ms[1:]))
    assert ms[0] == d["start"] and ms[-1] == d["goal"]
    assert STATS_KEYS <= set(d["stats"])
    assert d["stats"]["nodes_generated"] > 0 and d["stats"]["path_length"] > 0


def test_a_plan_says_its_distance_and_its_guide_grid():
    d = one_json(ma2k("plan", "--scenario", "shelf-bays", "--json").stdout)  # a whole-arm task: grid
    assert (d["distance"], d["guide_spacing"]) == ("grid", 48)
    guide = d["stats"]["guide"]
    assert guide["spacing"] == 48 and guide["clearances"] > 0 and guide["sees_target"] is True
    d = one_json(ma2k("plan", "--scenario", "shelf-bays", "--distance", "straight", "--json").stdout)
    assert (d["distance"], d["guide_spacing"], d["stats"].get("guide")) == ("straight", None, None)


def test_a_guide_grid_that_sees_no_route_to_the_goal_is_said():
    # two points per joint (0 and 999): none of them sees the goal, so the straight order
    p = ma2k("plan", "--scenario", "bin-over-wall", "--guide-spacing", "999")
    assert p.returncode == 0, p.stderr
    assert "guide grid (spacing 999) saw no route to its target" in p.stdout
    assert "saw no route" not in ma2k("plan", "--scenario", "bin-over-wall").stdout
    p = ma2k("plan", "--scenario", "bin-over-wall", "--guide-spacing", "7")
    assert p.returncode == 2 and "guide_spacing must be an integer 8..999" in one_line(p.stderr)


def test_plan_without_json_prints_a_summary():
    p = ma2k("plan", "--scenario", "one-wall")
    assert p.returncode == 0, p.stderr
    assert "one-wall: solved" in p.stdout
    assert "nodes generated" in p.stdout
    # where its time went: the three parts add up to the plan's time (each rounded to 0.1 ms)
    m = re.search(r", ([0-9.]+) ms \(search ([0-9.]+) ms, route and check ([0-9.]+) ms, the rest ([0-9.]+) ms\)",
                  p.stdout)
    assert m is not None, p.stdout
    total, *parts = (float(v) for v in m.groups())
    assert all(v > 0 for v in parts) and abs(sum(parts) - total) <= 0.2


def test_no_shortcut_follows_the_search_nodes(plain_json):
    p = ma2k("plan", "--scenario", "one-wall", "--json", "--no-shortcut")
    assert p.returncode == 0, p.stderr
    d = one_json(p.stdout)
    assert d["stats"]["shortcut"] is False and plain_json["stats"]["shortcut"] is True
    assert d["stats"]["nodes_generated"] == plain_json["stats"]["nodes_generated"]
    assert len(d["micro_steps"]) == plain_json["stats"]["micro_steps_without_shortcut"]
    assert len(plain_json["micro_steps"]) < len(d["micro_steps"])
    assert d["micro_steps"][0] == plain_json["micro_steps"][0] and d["micro_steps"][-1] == d["goal"]


def test_no_polish_keeps_the_joined_path_as_the_trees_made_it():
    # pillar-tables, K3 = 1, K4 = 100: the trees meet round the far side of a pillar
    runs = [ma2k("plan", "--scenario", "pillar-tables", "--bidirectional", "--json", *extra)
            for extra in ((), ("--no-polish",))]
    for p in runs:
        assert p.returncode == 0, p.stderr
    polished, raw = (one_json(p.stdout) for p in runs)
    assert polished["stats"]["polish"] is True and raw["stats"]["polish"] is False
    assert "polish_nodes" not in raw["stats"] and polished["stats"]["polish_nodes"] > 0
    assert polished["stats"]["micro_steps_before_polish"] == len(raw["micro_steps"]) > len(polished["micro_steps"])
    assert polished["stats"]["nodes_x"] == raw["stats"]["nodes_x"]  # the same search


def test_polish_polishes_a_sequential_plan_too():
    # shelf-bays: the sequential route goes the long way round a board; --polish finds a
    # shorter way in its searches between the route's vertices
    runs = [ma2k("plan", "--scenario", "shelf-bays", "--json", *extra) for extra in ((), ("--polish",))]
    for p in runs:
        assert p.returncode == 0, p.stderr
    raw, polished = (one_json(p.stdout) for p in runs)
    assert raw["stats"]["polish"] is False and "polish_nodes" not in raw["stats"]
    assert polished["stats"]["polish"] is True and polished["stats"]["polish_splices"] >= 1
    assert polished["stats"]["micro_steps_before_polish"] == len(raw["micro_steps"]) > len(polished["micro_steps"])
    assert polished["stats"]["nodes_generated"] == raw["stats"]["nodes_generated"]  # the same search
    assert polished["micro_steps"][0] == raw["micro_steps"][0] and polished["micro_steps"][-1] == raw["micro_steps"][-1]


def test_plan_is_repeatable_across_processes(plain_json, with_files):
    d, _, _ = with_files
    assert d["micro_steps"] == plain_json["micro_steps"]
    assert d["stats"]["nodes_generated"] == plain_json["stats"]["nodes_generated"]


def test_bidirectional_json_reports_each_sides_counters_and_their_sums(plain_json):
    p = ma2k("plan", "--scenario", "one-wall", "--json", "--bidirectional", "--no-speedup")
    assert p.returncode == 0, p.stderr
    out = one_json(p.stdout)
    stats = out["stats"]
    sides = stats["per_side"]
    assert sorted(sides) == ["X", "Y"]
    assert (sides["X"]["nodes_generated"], sides["Y"]["nodes_generated"]) == (stats["nodes_x"], stats["nodes_y"])
    for key in ("nodes_generated", "nodes_expanded", "nodes_stored", "repeats", "redirects", "revised_descendants"):
        assert stats[key] == sides["X"][key] + sides["Y"][key], key
        assert sides["X"][key] > 0 and sides["Y"][key] > 0, key  # real counts, as the sequential run has
        assert plain_json["stats"][key] > 0, key
    for side in sides.values():  # a tree stores at most the nodes it generated, and its root
        assert side["nodes_stored"] <= side["nodes_generated"] + 1
    assert stats["cost"] == out["step"] * stats["path_length"]  # one meaning: the search path's g
    assert "per_side" not in plain_json["stats"]


def test_out_writes_a_sequence(with_files):
    d, seq_path, _ = with_files
    assert seq_path.is_file()
    seq = read_sequence(seq_path)
    assert len(seq.steps) >= 2
    park = seq.steps[0]
    assert park.joints == tuple(load_arm().park_units)
    assert not park.is_continuous_path
    last = seq.steps[-1]
    assert last.is_continuous_path
    assert [list(m) for m in last.micro_steps] == d["micro_steps"]
    assert list(last.joints) == d["goal"]
    # the step before the continuous path brings the arm to its first micro-step
    assert list(seq.steps[-2].joints) == d["micro_steps"][0]


def test_plot_writes_a_png(with_files):
    _, _, png = with_files
    data = png.read_bytes()
    assert len(data) > len(PNG_SIGNATURE)
    assert data.startswith(PNG_SIGNATURE)


def test_heuristic_a():
    p = ma2k("plan", "--scenario", "one-wall", "--heuristic", "A", "--json")
    assert p.returncode == 0, p.stderr
    d = one_json(p.stdout)
    assert d["status"] == "solved"
    assert (d["k1"], d["k2"]) == (1.0, 1.0)


# --- failures --------------------------------------------------------------------------------

def test_goal_inside_obstacle_exits_1(tmp_path):
    f = tmp_path / "bucket.toml"
    f.write_text(shipped_text("one-wall")
                 + '\n[[obstacle]]\nname = "bucket"\nmin = [0.0, 100.0, 50.0]\nmax = [60.0, 160.0, 150.0]\n')
    p = ma2k("plan", "--scenario", str(f))
    assert p.returncode == 1
    line = one_line(p.stderr)
    assert "invalid_goal" in line
    assert "bucket" in line


def test_goal_inside_obstacle_with_json_still_prints_the_result(tmp_path):
    f = tmp_path / "bucket.toml"
    f.write_text(shipped_text("one-wall")
                 + '\n[[obstacle]]\nname = "bucket"\nmin = [0.0, 100.0, 50.0]\nmax = [60.0, 160.0, 150.0]\n')
    p = ma2k("plan", "--scenario", str(f), "--json")
    assert p.returncode == 1
    assert "invalid_goal" in one_line(p.stderr)
    d = one_json(p.stdout)
    assert d["status"] == "invalid_goal" and d["micro_steps"] == []


@pytest.mark.parametrize("text", [
    "this is = = not toml\n",                                   # TOML syntax error
    'name = "x"\n[start]\nx = 400.0\ny = 0.0\nz = 100.0\n',     # no [goal]
    shipped_text("one-wall").replace("step = 7", 'step = "seven"'),
    "bogus_key = 1\n" + shipped_text("one-wall"),               # unknown top-level key
    shipped_text("one-wall") + '\n[start2]\nx = 1\n',           # unknown table
    shipped_text("one-wall").replace("[start]\n", "[start]\nazimth = 3.0\n"),  # unknown pose key
    pytest.param(shipped_text("one-wall") + '\nmxa = [1.0, 2.0, 3.0]\n',  # lands in [[obstacle]]
                 id="unknown-obstacle-key"),
], ids=["syntax", "missing-goal", "bad-step", "unknown-key", "unknown-table", "unknown-pose-key",
        "unknown-obstacle-key"])
def test_malformed_scenario_exits_2(tmp_path, text):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    p = ma2k("plan", "--scenario", str(f))
    assert p.returncode == 2, (p.returncode, p.stderr)
    line = one_line(p.stderr)
    assert line.startswith("ma2k plan:")
    assert p.stdout == ""


def test_unknown_scenario_exits_2(tmp_path):
    p = ma2k("plan", "--scenario", "no-such", cwd=tmp_path)
    assert p.returncode == 2
    line = one_line(p.stderr)
    assert "no-such" in line


def test_node_limit_exits_1():
    p = ma2k("plan", "--scenario", "one-wall", "--max-nodes", "10")
    assert p.returncode == 1
    assert "node_limit" in one_line(p.stderr)


def test_bad_usage_exits_2():
    p = ma2k("plan", "--scenario", "one-wall", "--heuristic", "Z")
    assert p.returncode == 2
    p = ma2k("plan")
    assert p.returncode == 2


# --- other commands --------------------------------------------------------------------------

def test_scenarios_lists_the_shipped_names():
    assert SCRIPT.is_file()
    p = subprocess.run([str(SCRIPT), "scenarios"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    rows = [line.split()[:3] for line in p.stdout.splitlines() if line.strip()]
    assert [r[0] for r in rows] == list(SHIPPED)
    # each one's collision model and heuristic distance
    assert rows == [[n, "wrist-centre", "straight"] for n in ("one-wall", "two-obstacles", "three-obstacles")] + \
        [[n, "whole-arm", "grid"] for n in ("bin-over-wall", "shelf-bays", "pillar-tables")]


def _bench_rows(stdout: str) -> list[dict]:
    rows = [json.loads(line) for line in stdout.splitlines() if line.strip()]
    for r in rows:
        assert {"scenario", "heuristic", "nodes_generated"} <= set(r)
    return rows


def test_bench_sequential_json_rows():
    """Without one-wall there is no repeat-tolerance study: just the A/B/C rows."""
    p = ma2k("bench", "sequential", "--json", "--scenario", "two-obstacles", "--repeats", "1")
    assert p.returncode == 0, p.stderr
    rows = _bench_rows(p.stdout)
    assert [(r["scenario"], r["heuristic"]) for r in rows] == [
        ("two-obstacles", "A"), ("two-obstacles", "B"), ("two-obstacles", "C")]
    assert all(r["status"] == "solved" and r["nodes_generated"] > 0 for r in rows)
    assert not any("study" in r for r in rows)


def test_bench_sequential_one_wall_with_study():
    """A/B/C on one-wall, then the repeat-tolerance study (tolerances 6..0, heuristic C).
    About 17 s: tolerances 1 and 0 drive the search to 100k-300k nodes."""
    p = ma2k("bench", "sequential", "--json", "--scenario", "one-wall", "--repeats", "1")
    assert p.returncode == 0, p.stderr[-2000:]
    rows = _bench_rows(p.stdout)
    main = [r for r in rows if "study" not in r]
    study = [r for r in rows if r.get("study") == "repeat_tolerance"]
    assert [r["heuristic"] for r in main] == ["A", "B", "C"]
    assert all(r["scenario"] == "one-wall" for r in rows)
    assert sorted(r["repeat_tolerance"] for r in study) == list(range(0, 7))
    default = next(r for r in study if r["repeat_tolerance"] == 6)  # the default tolerance
    assert default["status"] == "solved"
    assert default["nodes_generated"] == main[2]["nodes_generated"]


def _subparsers(ap: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in ap._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_the_readme_synopsis_names_every_option_of_every_command() -> None:
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    missing = []
    for name, sub in _subparsers(cli.parser()).items():
        nested = [a for a in sub._actions if isinstance(a, argparse._SubParsersAction)]
        parsers = {name: sub} | ({f"{name} {k}": v for k, v in nested[0].choices.items()} if nested else {})
        for label, p in parsers.items():
            assert f"ma2k {label.split()[0]}" in readme, f"README has no synopsis of ma2k {label}"
            for action in p._actions:
                if action.help == argparse.SUPPRESS:  # internal flags, e.g. for spawned processes
                    continue
                for opt in action.option_strings:
                    if opt.startswith("--") and opt != "--help" and opt not in readme:
                        missing.append(f"ma2k {label} {opt}")
    assert not missing, f"options the README does not name: {missing}"


def test_replay_of_a_broken_recording_says_so_before_joining_the_bus(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes((Path(__file__).parents[1] / "data" / "one-wall-lockstep.mcap").read_bytes()[:300])
    for path in (bad, truncated, tmp_path / "missing.mcap"):
        # no router anywhere: the file is judged first, so the answer comes at once
        p = ma2k("replay", str(path), "--fast", "--connect", "tcp/127.0.0.1:9", timeout=30)
        assert p.returncode == 2, p.stderr
        assert str(path) in p.stderr and "cannot join the bus" not in p.stderr


def test_record_to_an_unwritable_path_fails_before_waiting_for_the_bus(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for out in (blocker / "rec.mcap", tmp_path):  # below a file; a folder itself
        # a long-running command waits for its router for ever: only the early check ends it
        p = ma2k("record", "--out", str(out), "--duration", "1", "--connect", "tcp/127.0.0.1:9", timeout=30)
        assert p.returncode == 2 and "cannot write recording" in p.stderr, p.stderr
    assert sorted(q.name for q in tmp_path.iterdir()) == ["a-file"]  # nothing left behind


@pytest.mark.parametrize("args,what", [
    (("searcher", "--id", "bad id!"), "searcher must be"),
    (("robotd", "--robot-id", "r/1"), "robot must be"),
    (("router", "--prefix", "a//b"), "key prefix"),
    (("searcher", "--prefix", "ma\u00dfk"), "key prefix"),
    (("record", "--out", "x.mcap", "--session", "s s"), "session must be"),
])
def test_long_running_commands_refuse_bad_names_before_waiting_for_the_bus(tmp_path: Path, args, what) -> None:
    # each would wait for its router for ever: only the check of the names ends it
    p = ma2k(*args, "--connect", "tcp/127.0.0.1:9", cwd=tmp_path, timeout=30)
    assert p.returncode == 2 and what in p.stderr, p.stderr


def test_a_goal_equal_to_the_start_is_a_plan_that_stays_put(tmp_path: Path) -> None:
    text = (resources.files("ma2k_bus.world") / "data" / "one-wall.toml").read_text()
    goal = text[text.index("[goal]"):text.index("[[obstacle]]")]
    same = text.replace(goal, goal.replace("x = 28.0", "x = 400.0").replace("y = 129.0", "y = 0.0"))
    assert same != text
    (tmp_path / "same.toml").write_text(same)
    for extra in ((), ("--bidirectional",)):
        p = ma2k("plan", "--scenario", str(tmp_path / "same.toml"), *extra)
        assert p.returncode == 0, p.stderr
        assert "T = 0 nodes generated" in p.stdout and "P = –" in p.stdout
        p = ma2k("plan", "--scenario", str(tmp_path / "same.toml"), "--json", *extra)
        out = json.loads(p.stdout)
        assert out["status"] == "solved" and all(row == out["start"] for row in out["micro_steps"])


@pytest.mark.parametrize("option,what", [("--out", "the sequence"), ("--json-out", "the JSON"),
                                         ("--plot", "the plot")])
def test_plan_refuses_an_unwritable_output_before_planning(tmp_path: Path, option: str, what: str) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    folder = tmp_path / "a-folder.png"  # a name --plot would take, were it a file
    folder.mkdir()
    for target in (blocker / "out.png", folder):  # below a file; a folder itself
        p = ma2k("plan", "--scenario", "three-obstacles", option, str(target))
        assert p.returncode == 2 and f"cannot write {what}" in p.stderr, p.stderr
        assert p.stdout == ""  # nothing was planned
    assert sorted(q.name for q in tmp_path.iterdir()) == ["a-file", "a-folder.png"]
    assert list(folder.iterdir()) == []


def test_sweep_and_results_refuse_an_unwritable_folder(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for args in (("sweep", "--quick", "--out"), ("results", "--quick", "--docs")):
        p = ma2k(*args, str(blocker / "inside"))
        assert p.returncode == 2 and "cannot write" in p.stderr, p.stderr


# --- options that contradict each other or would be ignored ----------------------------------

NO_ROUTER = ("--connect", "tcp/127.0.0.1:9")  # nothing listens there: a wait would end in "cannot join"


@pytest.mark.parametrize("argv,says", [
    (("--bidirectional", "--distributed"), "give one of them"),
    (("--spawn",), "--spawn starts what the plan needs"),
    (("--bidirectional", "--mode", "free"), "--mode free needs --distributed"),
    (("--bidirectional", "--mode", "lockstep"), "--mode is the exchange of the distributed searchers"),
    (("--plot", "out.xyz"), "not .xyz"),
    (("--plot", "figure"), "not none"),
    (("--k3", "2"), "--k3 is an option of the bidirectional search"),
    (("--k5", "2"), "--k5 is an option of the bidirectional search"),
    (("--no-speedup",), "--no-speedup is an option of the bidirectional search"),
    (("--robot-id", "r1"), "--robot-id names the robot daemon"),
    (("--heuristic", "A", "--k2", "5"), "--heuristic A sets both K1 and K2"),
    (("--polish", "--no-polish"), "--polish and --no-polish contradict each other"),
    (("--polish", "--no-shortcut"), "--polish works on the shortcut route"),
    (("--polish", "--bidirectional"), "--polish is for a sequential plan"),
    (("--find-timeout", "5"), "--find-timeout bounds the wait"),
    (NO_ROUTER, "the bus options"),
    (("--distributed", "--spawn", *NO_ROUTER), "--spawn runs its own router"),
    (("--execute", "--spawn", "--config", "x.json5"), "--spawn runs its own router"),
    (("--distributed", "--find-timeout", "0", *NO_ROUTER), "--find-timeout must be a positive number"),
    (("--distributed", "--k5", "200", "--find-timeout", "1", *NO_ROUTER), "k5 must be an integer 1..100"),
    (("--distributed", "--k4", "-1", "--find-timeout", "1", *NO_ROUTER), "k4 must be a finite number >= 0"),
    (("--execute", "--secure", "no-such-folder"), "--secure no-such-folder: no ca.pem there"),
    (("--secure", "no-such-folder"), "the bus options"),
])
def test_plan_refuses_contradictory_or_ignored_options_before_any_work(tmp_path, monkeypatch, capsys,
                                                                       argv, says) -> None:
    monkeypatch.chdir(tmp_path)
    code = cli.main(["plan", "--scenario", "one-wall", "--out", "plan.ma2kseq", *argv])
    err = capsys.readouterr()
    assert code == 2, err
    (line,) = err.err.splitlines()
    assert line.startswith("ma2k plan: ") and says in line, line
    assert "cannot join the bus" not in line and err.out == ""
    assert list(tmp_path.iterdir()) == []  # nothing planned, nothing written


@pytest.mark.parametrize("argv,says", [
    (("bench", "--json", "sequential"), "a benchmark's own --json comes after its name"),
    (("bench", "--seeds", "3", "sequential"), "--seeds and --json before a benchmark's name"),
    (("bench", "--vs", "ompl", "sequential"), "give it or sequential, not both"),
    (("bench", "sequential", "--repeats", "0"), "--repeats must be a positive number"),
    (("bench", "--vs", "ompl", "--seeds", "0"), "--seeds must be a positive number"),
    (("record", "--out", "x.mcap", "--duration", "0", *NO_ROUTER), "--duration must be a positive number"),
    (("replay", str(Path(__file__).parents[1] / "data" / "one-wall-lockstep.mcap"), "--speed", "0", *NO_ROUTER),
     "--speed must be a positive number"),
])
def test_other_commands_refuse_ignored_or_bad_options_before_any_work(tmp_path, monkeypatch, capsys,
                                                                      argv, says) -> None:
    monkeypatch.chdir(tmp_path)
    code = cli.main(list(argv))
    err = capsys.readouterr()
    assert code == 2, err
    (line,) = err.err.splitlines()
    assert says in line, line
    assert err.out == "" and list(tmp_path.iterdir()) == []


def test_spawn_with_execute_alone_plans_here_and_executes_on_a_spawned_robot_daemon() -> None:
    # a valid use of --spawn without --distributed: the sequential plan, run on the arm
    p = ma2k("plan", "--scenario", "one-wall", "--execute", "--spawn", "--json", timeout=120)
    assert p.returncode == 0, p.stderr
    out = one_json(p.stdout)
    assert out["stats"]["executed"] is True and "nodes_x" not in out["stats"]


# --- the words a user reads -------------------------------------------------------------------

def _all_parsers() -> dict[str, argparse.ArgumentParser]:
    out = {"ma2k": cli.parser()}
    for name, sub in _subparsers(out["ma2k"]).items():
        out[f"ma2k {name}"] = sub
        nested = [a for a in sub._actions if isinstance(a, argparse._SubParsersAction)]
        if nested:
            out |= {f"ma2k {name} {k}": v for k, v in nested[0].choices.items()}
    return out


def test_every_option_of_every_command_says_what_it_does() -> None:
    missing = [f"{label} {a.option_strings[0] if a.option_strings else a.dest}"
               for label, p in _all_parsers().items() for a in p._actions
               if a.help != argparse.SUPPRESS and not isinstance(a, argparse._SubParsersAction)
               and not (a.help or "").strip()]
    assert not missing, f"options without help text: {missing}"


# the project speaks of itself: the original work is "the original thesis", said once in the
# README with what it is; no internal names, no section signs (a random seed is fine)
WORDS_NOT_FOR_USERS = re.compile(r"\bseed\b|\bseed's\b|\bSPEC\b|§|PVM tag")


def test_help_readme_and_docs_use_no_word_a_user_was_never_told() -> None:
    root = Path(__file__).parents[2]
    texts = {label: p.format_help() for label, p in _all_parsers().items()}
    texts |= {str(f.relative_to(root)): f.read_text() for f in [root / "README.md", *(root / "docs").glob("*.md")]}
    found = {label: sorted(set(WORDS_NOT_FOR_USERS.findall(text))) for label, text in texts.items()}
    assert not {k: v for k, v in found.items() if v}, found
    readme = texts["README.md"]
    assert readme.count("doctoral thesis") == 1 and "*the original thesis*" in readme
    assert "tcp/127.0.0.1:7447" in readme and "[--scenario NAME]..." in readme


def test_help_opens_with_a_sentence_for_users_and_version_prints_the_version() -> None:
    from ma2k_bus import __version__
    p = ma2k("--help")
    assert p.returncode == 0
    first = p.stdout.split("\n\n")[1]  # after the usage line
    assert first.startswith("Plan collision-free motions for the TecQuipment MA2000 arm")
    assert "tcp/127.0.0.1:7447" in p.stdout
    p = ma2k("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"ma2k {__version__}"
