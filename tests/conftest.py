import sys
from pathlib import Path

# test helper modules (doubles, samples) import by their file name
sys.path.insert(0, str(Path(__file__).parent / "unit"))


def pytest_sessionstart(session: object) -> None:
    """Compile the search kernel (or load it from numba's cache) once, in this process,
    before any test starts a subprocess: on a fresh clone the first compile fills the cache
    that every later process (searchers, CLI runs) loads."""
    from ma2k_bus.search.compiled import kernel
    kernel()
