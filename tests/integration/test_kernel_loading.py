"""The compiled search kernel is compiled once and loaded from numba's cache afterwards;
commands that do not search never import numba (real subprocesses)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from netns import needs_root

MA2K = str(Path(sys.executable).parent / "ma2k")

#: what each command that does not search imports (cli.py's cmd_* functions)
NO_SEARCH = {
    "router": ["ma2k_bus.bus"],
    "robotd": ["ma2k_bus.bus", "ma2k_bus.robotd.controller", "ma2k_bus.robotd.daemon", "ma2k_bus.robotd.safety"],
    "record": ["ma2k_bus.bus", "ma2k_bus.outputs", "ma2k_bus.bus.record"],
    "replay": ["ma2k_bus.bus", "ma2k_bus.bus.record"],
}


def _numba_after(code: str) -> bool:
    probe = f"import sys\n{code}\nprint('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1] == "True"


@pytest.mark.parametrize("argv", [["--help"], ["scenarios"], ["plan", "--help"], ["robotd", "--help"]])
def test_commands_that_do_not_search_do_not_import_numba(argv: list[str]) -> None:
    code = ("from ma2k_bus.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass")
    assert not _numba_after(code)


@pytest.mark.parametrize("command", sorted(NO_SEARCH))
def test_daemons_and_recording_do_not_import_numba(command: str) -> None:
    code = "import ma2k_bus.cli\n" + "\n".join(f"import {m}" for m in NO_SEARCH[command])
    assert not _numba_after(code)


def test_a_plan_imports_numba() -> None:
    """The probe can tell: a search does import it."""
    code = ("from ma2k_bus.planner import plan\nfrom ma2k_bus.world import load_scenario\n"
            "assert plan(load_scenario('one-wall')).solved")
    assert _numba_after(code)


def _plan(env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([MA2K, "plan", "--scenario", "one-wall", "--json"], capture_output=True,
                          text=True, env=env, timeout=300)


def test_the_kernel_compiles_once_and_says_so(tmp_path: Path) -> None:
    """With an empty numba cache the first plan compiles and says so in one line on
    stderr; the next process loads the cache, says nothing, and plans the same bytes.

    On a fresh clone the suite's own first plan (tests/conftest.py) was that first plan,
    into the real cache, and its output is judged here; otherwise a plan compiles into an
    empty cache of its own."""
    first_run = os.environ.get("MA2K_TEST_FIRST_COMPILE")
    if first_run and Path(first_run).exists():
        env = dict(os.environ)
        first = subprocess.CompletedProcess([MA2K], **json.loads(Path(first_run).read_text()))
        cache = None
    else:
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
        first = _plan(env)
        cache = tmp_path / "cache"
    runs = [first, _plan(env)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    lines = [line for line in runs[0].stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("compiling the search kernel, once: "), runs[0].stderr
    assert "compiling" not in runs[1].stderr
    if cache is not None:
        assert any(cache.rglob("*.nbi"))  # numba's index files: the cache is there
    plans = [json.loads(r.stdout) for r in runs]
    for p in plans:  # everything but the timings
        for key in ("wall_time_s", "nodes_per_second", "search_s", "finish_s"):
            p["stats"].pop(key)
    assert plans[0] == plans[1]


def test_a_warm_process_compiles_nothing() -> None:
    """After the first compile, a process that plans every way a user can (sequential,
    polished, the straight distance, bidirectional with either meeting, a distributed
    searcher's round, on a wrist-centre and a whole-arm scenario) loads every function it
    calls from the cache: numba counts a cache miss for each function it had to compile,
    silently, and there are none."""
    code = """
from numba.core.registry import CPUDispatcher
from ma2k_bus.search.compiled import kernel
from ma2k_bus.planner import plan, plan_bidirectional, PlanOptions
from ma2k_bus.world import load_scenario
from ma2k_bus.search.bidirectional import BiConfig, NodeBatch, Searcher
from ma2k_bus.search.astar import SearchConfig
from ma2k_bus.world.collision import CSpaceBoxes
k = kernel()
for name in ("one-wall", "shelf-bays"):
    sc = load_scenario(name)
    assert plan(sc).solved and plan(sc, options=PlanOptions(polish=True)).solved
    assert plan(sc, options=PlanOptions(distance="straight")).solved
    assert plan_bidirectional(sc).solved and plan_bidirectional(sc, meeting="first").solved
boxes = CSpaceBoxes([((20, 0, 0), (24, 40, 30))])
cfg = BiConfig(search=SearchConfig(units_max=60))
sx, sy = Searcher("X", (5, 5, 5), (40, 20, 10), cfg, boxes), Searcher("Y", (40, 20, 10), (5, 5, 5), cfg, boxes)
sx.run_round(); sy.run_round()
b = sy.take_batch()
sx.receive(NodeBatch(b.coords.copy(), b.g.copy()))
sx.run_round()
misses = {n: sum(d._cache_misses.values()) for n in dir(k)
          if isinstance(d := getattr(k, n), CPUDispatcher) and sum(d._cache_misses.values())}
print(misses)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "{}", out.stdout
    assert "compiling" not in out.stderr


def _seed(folder: Path) -> Path:
    """A copy of the compiled kernel of this tree (its in-tree cache) laid out in
    ``folder`` as numba lays out a cache folder named by NUMBA_CACHE_DIR; the copy's
    folder for kernel.py."""
    import hashlib
    import shutil

    from ma2k_bus.search import compiled
    search = Path(compiled.__file__).resolve().parent
    sub = folder / f"search_{hashlib.sha1(str(search).encode()).hexdigest()}"  # numba's subpath
    shutil.copytree(search / "__pycache__", sub, ignore=shutil.ignore_patterns("*.pyc"))
    return sub


def _plan_with_nowhere_to_cache(tmp_path: Path, seed: bool, mode: int = 0o700) -> subprocess.CompletedProcess:
    """``ma2k plan`` where numba can cache neither beside the sources (the source tree
    mounted read-only, in a mount namespace of its own) nor in the user's cache folder
    (HOME read-only too), as for a service's account without a home; TMPDIR is
    ``tmp_path``. ``seed``: its folder there starts with a copy of the compiled kernel
    (numba's own layout for a cache folder), so that the test need not compile it."""
    from ma2k_bus.search import compiled
    src = Path(compiled.__file__).resolve().parents[2]  # the tree that holds ma2k_bus
    home = tmp_path / "home"
    home.mkdir()
    folder = tmp_path / f"ma2k-numba-{os.getuid()}"
    folder.mkdir(mode=mode)
    folder.chmod(mode)
    if seed:
        _seed(folder)
    script = (f"mount --bind {src} {src} && mount -o remount,bind,ro {src} && "
              f"mount --bind {home} {home} && mount -o remount,bind,ro {home} && "
              f"exec {MA2K} plan --scenario one-wall --json")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"), TMPDIR=str(tmp_path))
    return subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                          capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)


@needs_root  # a mount namespace
def test_with_nowhere_to_cache_the_kernel_is_cached_in_a_folder_of_the_users_own(tmp_path: Path) -> None:
    """numba gives up with "no locator available" when it can write neither beside the
    sources nor in the user's cache folder (the plan died of it); the kernel then goes to
    the user's own folder under TMPDIR, and the plan says where."""
    r = _plan_with_nowhere_to_cache(tmp_path, seed=True)
    assert r.returncode == 0, r.stderr
    folder = tmp_path / f"ma2k-numba-{os.getuid()}"
    assert f"cached in {folder}" in r.stderr and "NUMBA_CACHE_DIR" in r.stderr
    assert "compiling" not in r.stderr  # loaded from that folder: numba used it
    assert json.loads(r.stdout)["status"] == "solved"


@needs_root  # a mount namespace
def test_a_cache_folder_that_others_can_write_to_is_refused(tmp_path: Path) -> None:
    """Compiled code is loaded from the folder: one that others can write to is not used;
    the plan ends with a clear error, not a traceback."""
    r = _plan_with_nowhere_to_cache(tmp_path, seed=False, mode=0o777)
    assert r.returncode != 0
    assert "only it can write to" in r.stderr and "NUMBA_CACHE_DIR" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_an_unreadable_entry_of_the_cache_is_compiled_again(tmp_path: Path) -> None:
    """A cache file cut short (a crash while it was written, a partial copy) made every
    later plan die of numba's UnpicklingError. Now the plan says which entry, compiles it
    again and plans; the next process compiles whatever else that entry's index held
    (saying so, as any compile), and the one after loads everything, silently."""
    from ma2k_bus.search import compiled
    sub = _seed(tmp_path / "cache")
    assert (sub / compiled._stamp_path(compiled.kernel()).name).exists()  # the copy is warm
    # path_to_root: a plan calls it, and it compiles in a moment (a worked-on tree may hold
    # older entries)
    entries = list(sub.glob("kernel.path_to_root-*.nbc"))
    assert entries
    for entry in entries:
        entry.write_bytes(entry.read_bytes()[:100])
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [_plan(env) for _ in range(3)]
    for r in runs:
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["status"] == "solved"
    assert "unreadable entry for path_to_root" in runs[0].stderr and "compiling it again" in runs[0].stderr
    assert runs[1].stderr.startswith("compiling the search kernel, once: ")
    assert "unreadable" not in runs[1].stderr + runs[2].stderr
    assert runs[2].stderr == ""


@needs_root  # a mount namespace
def test_a_full_disk_leaves_the_kernel_compiled_in_memory(tmp_path: Path) -> None:
    """numba could not write its cache (a full disk): the plan died of "No space left on
    device". Now the process runs the function compiled in memory and says so, does not
    stamp the cache warm, and the next process compiles what is missing again, saying so.
    A copy of the compiled kernel in a filesystem of its own (a tmpfs in a mount namespace),
    the entries of path_to_root (which a plan calls, and which compiles in a moment) and the
    stamp taken out and the rest of the space filled."""
    sub = _seed(tmp_path / "seed")
    cache = tmp_path / "cache"
    cache.mkdir()
    script = (f"mount -t tmpfs -o size=256m tmpfs {cache} && cp -r {tmp_path / 'seed'}/. {cache}/ && "
              f"rm {cache / sub.name}/kernel.path_to_root-* {cache / sub.name}/ma2k-kernel-*.warm && "
              f"(cat /dev/zero > {cache}/filler 2>/dev/null; true) && "
              f"for i in 1 2; do {MA2K} plan --scenario one-wall --json > {tmp_path}/plan$i.json "
              f"2> {tmp_path}/plan$i.err || exit 1; done; ls {cache / sub.name} > {tmp_path}/left")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    r = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script],
                       capture_output=True, text=True, env=env, timeout=600)
    errs = [(tmp_path / f"plan{i}.err").read_text() for i in (1, 2)]
    assert r.returncode == 0, r.stderr + "".join(errs)
    for i, err in zip((1, 2), errs):
        assert json.loads((tmp_path / f"plan{i}.json").read_text())["status"] == "solved"
        lines = err.splitlines()
        assert lines[0].startswith("compiling the search kernel, once: ") and lines[0].endswith("(not all cached)")
        assert "could not write the search kernel's cache (No space left on device)" in lines[1]
    assert not [n for n in (tmp_path / "left").read_text().split() if n.endswith(".warm")]
