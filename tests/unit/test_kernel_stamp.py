"""The stamp that says numba's cache holds the compiled kernel (compiled.py).

numba keeps one index per compiled function and source file, keyed by the source's
content: two versions of kernel.py in the same place overwrite each other's entries, and
going back to a version compiles its functions again, one at a time as they are called.
The stamp must then be gone, so that the process compiles everything at once and says
so. These tests drive the stamp's bookkeeping with a stand-in for the kernel module (its
source files and cache folder in a temporary directory) and a stand-in for the compile.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from ma2k_bus.search import compiled


def _module(tmp_path: Path, version: str) -> SimpleNamespace:
    src = tmp_path / "src"
    src.mkdir(exist_ok=True)
    for name in ("kernel.py", "kernel_layout.py", "compiled.py"):
        (src / name).write_text(f"# {name}, {version}\n")
    cache = SimpleNamespace(_cache_path=str(tmp_path / "cache"))
    return SimpleNamespace(__file__=str(src / "kernel.py"), run_search=SimpleNamespace(_cache=cache))


def _warm(module: SimpleNamespace, capsys: pytest.CaptureFixture[str]) -> bool:
    """Whether the kernel was compiled (the stand-in called), and that it said so in one line."""
    calls = []
    compiled._ensure_warm(module, lambda: calls.append(1))  # type: ignore[arg-type]
    err = capsys.readouterr().err
    if calls:
        assert err.startswith("compiling the search kernel, once: ") and err.count("\n") == 1, err
    else:
        assert err == ""
    return bool(calls)


def test_a_version_compiles_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    module = _module(tmp_path, "a")
    assert _warm(module, capsys)
    assert compiled._stamp_path(module).exists()  # type: ignore[arg-type]
    assert not _warm(module, capsys)


def test_going_back_to_a_version_compiles_it_again(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """a, then b in the same place, then a again: b's compile overwrote a's entries."""
    a = _module(tmp_path, "a")
    assert _warm(a, capsys)
    stamp_a = compiled._stamp_path(a)  # type: ignore[arg-type]
    b = _module(tmp_path, "b")
    stamp_b = compiled._stamp_path(b)  # type: ignore[arg-type]
    assert stamp_b != stamp_a and stamp_b.parent == stamp_a.parent
    assert _warm(b, capsys)
    assert stamp_b.exists() and not stamp_a.exists()
    a = _module(tmp_path, "a")
    assert _warm(a, capsys)
    assert stamp_a.exists() and not stamp_b.exists()
    assert not _warm(a, capsys)


def test_another_machines_stamp_of_the_same_version_stays(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """numba keeps each processor's compiled code beside the others' in one index: a cache
    shared by two machines is compiled once on each, and one's stamp does not undo the
    other's; another version's stamp goes, whatever machine wrote it."""
    a = _module(tmp_path, "a")
    stamp = compiled._stamp_path(a)  # type: ignore[arg-type]
    prefix, machine, python = stamp.name.rsplit("-", 2)
    other_machine = stamp.with_name(f"{prefix}-{'0' * len(machine)}-{python}")
    other_version = stamp.with_name(f"ma2k-kernel-{'0' * 16}-{'0' * len(machine)}-{python}")
    other_python = stamp.with_name(f"ma2k-kernel-{'0' * 16}-{machine}-py20.warm")
    stamp.parent.mkdir(parents=True)
    for p in (other_machine, other_version, other_python):
        p.write_text("")
    assert _warm(a, capsys)
    assert stamp.exists() and other_machine.exists() and not other_version.exists()
    assert other_python.exists()  # another Python's index files are its own


def test_a_process_that_finds_another_compiling_waits_and_compiles_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two processes that need the kernel at once on one cache (two searchers started
    together): the second waits for the first's compile, says so, and loads it."""
    import subprocess
    import sys
    module = _module(tmp_path, "a")
    stamp = compiled._stamp_path(module)  # type: ignore[arg-type]
    stamp.parent.mkdir(parents=True)
    holder = subprocess.Popen(
        [sys.executable, "-c", (
            "import fcntl, sys, time\n"
            f"f = open({str(stamp.parent / 'ma2k-kernel.lock')!r}, 'a')\n"
            "fcntl.flock(f, fcntl.LOCK_EX)\n"
            "print('holding', flush=True)\n"
            "time.sleep(1.0)\n"
            f"open({str(stamp)!r}, 'w').write('compiled')\n"
            "fcntl.flock(f, fcntl.LOCK_UN)\n")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "holding"
        calls: list[int] = []
        compiled._ensure_warm(module, lambda: calls.append(1))  # type: ignore[arg-type]
    finally:
        holder.wait(timeout=30)
    err = capsys.readouterr().err
    assert calls == []
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("another process is compiling the search kernel; waiting for it: ")
    assert float(lines[0].rsplit(": ", 1)[1].removesuffix(" s")) >= 0.5


def test_the_kernel_names_the_layout_it_was_written_for() -> None:
    """numba's cache goes by kernel.py's text and keeps the constants it compiled in: a
    change of kernel_layout.py alone would leave the compiled code with the old ones
    (column numbers, parameter slots) while the Python side uses the new. The layout's
    digest written in kernel.py makes every change of the layout a change of kernel.py."""
    import hashlib

    from ma2k_bus.search import kernel
    layout = Path(kernel.__file__).with_name("kernel_layout.py").read_bytes()
    assert kernel.LAYOUT_SHA256 == hashlib.sha256(layout).hexdigest()[:16], (
        "kernel_layout.py changed: write its new digest into kernel.LAYOUT_SHA256")
