"""The README's main job, end to end: router, two searchers, robot daemon and parent as
real processes; plan one-wall, execute it, write the outputs, stop everything."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path


def test_the_main_job_plans_executes_and_stops_everything(tmp_path: Path) -> None:
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    line = next(l for l in readme.splitlines() if "ma2k plan" in l and "--spawn" in l)
    args = line.split(".venv/bin/ma2k", 1)[1].split()
    args = [re.sub(r"^out/", f"{tmp_path}/", a) for a in args]
    done = subprocess.run([sys.executable, "-m", "ma2k_bus.cli", *args], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads((tmp_path / "one-wall.json").read_text())
    assert result["status"] == "solved"
    assert result["stats"]["executed"] is True
    assert result["stats"]["final_position_error_units"] <= 3
    assert (tmp_path / "one-wall.ma2kseq").stat().st_size > 0
    assert (tmp_path / "one-wall.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "executed on robot" in done.stdout
    # what it does is said as it goes: the processes started, the wait for them, the plan,
    # the plan's summary before the arm moves, then the arm
    said = done.stderr.replace("\r", "\n")
    steps = ["ma2k plan: started a router on", "ma2k plan: planning on searchers",
             "ma2k plan: robot ma2000: moving to the start", "executing ["]
    if "two idle searchers" in said:  # said only when the searchers were not idle at once
        steps.insert(1, "two idle searchers")
    assert all(s in said for s in steps), said[-2000:]
    assert [said.index(s) for s in steps] == sorted(said.index(s) for s in steps), said[-2000:]
    assert done.stdout.index("one-wall: solved") < done.stdout.index("executed on robot")
    assert done.stdout.index("executed on robot") < done.stdout.index("speedup")
    # nothing left running: no searcher or daemon of ours outlives the command (ours: run by
    # this interpreter on the router it started; other work on the machine may run its own)
    endpoint = re.search(r"started a router on (\S+),", said).group(1)
    leftovers = [line for line in _command_lines() if line.startswith(f"{sys.executable} -m ma2k_bus.cli ")
                 and f"--connect {endpoint} " in line]
    assert not leftovers, leftovers


def _command_lines() -> list[str]:
    """Every running process's command line (from /proc: no ps needed)."""
    lines = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                raw = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            lines.append(raw.replace(b"\0", b" ").decode(errors="replace"))
    return lines
