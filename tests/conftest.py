import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

# test helper modules (doubles, samples) import by their file name
sys.path.insert(0, str(Path(__file__).parent / "unit"))


def pytest_sessionstart(session: object) -> None:
    """Compile the search kernel (or load it from numba's cache) once, before any test
    starts a subprocess: on a fresh clone the first compile fills the cache that every later
    process (searchers, CLI runs) loads. When the cache is cold the compile is done by a
    real ``ma2k plan`` process, as a user's first plan after install would be, and its
    output is kept for the test of that first plan (so a fresh clone compiles once, not
    twice)."""
    from ma2k_bus.search import compiled
    from ma2k_bus.search import kernel as module

    if not compiled._stamp_path(module).exists():
        ma2k = str(Path(sys.executable).parent / "ma2k")
        run = subprocess.run([ma2k, "plan", "--scenario", "one-wall", "--json"], capture_output=True,
                             text=True, timeout=600)
        # the output goes to the test of the first plan through the environment (a file: it
        # must outlive this hook, and subprocesses of the tests may look too)
        record = Path(tempfile.mkdtemp(prefix="ma2k-first-compile-")) / "plan.json"
        record.write_text(json.dumps({"returncode": run.returncode, "stdout": run.stdout, "stderr": run.stderr}))
        os.environ["MA2K_TEST_FIRST_COMPILE"] = str(record)
    compiled.kernel()


def pytest_sessionfinish(session: object) -> None:
    """The first plan's output goes with the session."""
    record = os.environ.get("MA2K_TEST_FIRST_COMPILE")
    if record:
        Path(record).unlink(missing_ok=True)
        Path(record).parent.rmdir()
