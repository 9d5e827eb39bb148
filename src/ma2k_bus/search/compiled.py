"""Loading the compiled search kernel: once per process, compiled once per installation.

:func:`kernel` imports :mod:`ma2k_bus.search.kernel` (and so numba) on first use, never at
import time, so that commands that do not search start without it. numba keeps the
compiled code in its cache (beside the sources, or the user's cache folder where those are
read-only, or else a folder of the user's own under the temporary folder:
:func:`_import_kernel`); later processes load it from there. The first process to need the
kernel after an install or a change of the kernel compiles it, and says so in one line on
stderr; one process at a time compiles into a cache folder, and another that needs it
meanwhile waits for it (:func:`_compile_lock`). The
cache is marked warm by a stamp file in numba's cache folder, named after the kernel's
source, numba's and Python's versions and the processor numba compiles for (a stamp of
another version of the source is removed when this one is written: see
:func:`_ensure_warm`); :func:`warm` compiles every function the search
calls, with the argument types it calls them with, so that nothing compiles later, and a
warm process loads only the functions it calls.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import stat
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import Any

from ma2k_bus.errors import ConfigError

_kernel: ModuleType | None = None
_warming: ModuleType | None = None  # the module while warm() runs (it calls kernel() itself)
_loading = threading.RLock()  # a searcher loads it in a thread of its own while requests come


class _Run:
    """This process's compile: whether its line on stderr is open (what to say after it
    waits in ``notes``), and whether numba could not write an entry of the cache."""
    compiling = False
    unsaved = False
    notes: list[str] = []


def kernel() -> ModuleType:
    """The compiled kernel module, warmed (compiled or loaded from the cache) on first use;
    other threads that ask meanwhile wait for it."""
    global _kernel, _warming
    if _kernel is None:
        with _loading:
            if _kernel is None:
                if _warming is not None:  # warm() itself, in this thread
                    return _warming
                module = _warming = _import_kernel()
                try:
                    _guard_cache(module)
                    _ensure_warm(module)
                finally:
                    _warming = None
                _kernel = module
    return _kernel


def _guard_cache(module: ModuleType) -> None:
    """numba's cache, made safe to use for the kernel's functions:

    - an entry that cannot be read (a file cut short or overwritten: a crash while it was
      written, a partial copy of the cache) raised out of numba's loading in every later
      process; now it is taken as not cached: the process says so and compiles the
      function again, and the function's index file and the kernel's stamp are removed
      (numba writes a fresh index, and the next process compiles whatever else it held,
      saying so);
    - an entry that cannot be written (a full disk) ended the plan; now the function runs
      compiled in memory, the process says so once, and the kernel is not stamped warm,
      so that a later process compiles what is missing, saying so.
    """
    from numba.core.registry import CPUDispatcher
    for name in dir(module):
        dispatcher = getattr(module, name)
        if not isinstance(dispatcher, CPUDispatcher):
            continue
        cache = dispatcher._cache
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        if isinstance(index, str):
            cache.load_overload = _tolerant_load(name, cache.load_overload, Path(index), module)
            cache.save_overload = _tolerant_save(cache.save_overload)


def _say(note: str) -> None:
    """A line on stderr, after the compile's line if that is open."""
    if _Run.compiling:
        _Run.notes.append(note)
    else:
        sys.stderr.write(note)
        sys.stderr.flush()


def _tolerant_load(name: str, load: Callable[..., Any], index: Path, module: ModuleType) -> Callable[..., Any]:
    def load_overload(sig: Any, target_context: Any) -> Any:
        try:
            return load(sig, target_context)
        except Exception as exc:  # whatever an unreadable file makes pickle or LLVM raise
            _say(f"numba's cache of the search kernel has an unreadable entry for {name} "
                 f"({type(exc).__name__}: {exc}): compiling it again\n")
            for path in (index, _stamp_path(module)):
                try:
                    path.unlink(missing_ok=True)
                except OSError:
                    pass  # numba overwrites the entry when it saves the new one
            return None
    return load_overload


def _tolerant_save(save: Callable[..., Any]) -> Callable[..., Any]:
    def save_overload(sig: Any, data: Any) -> None:
        try:
            save(sig, data)
        except OSError as exc:
            if not _Run.unsaved:
                _say(f"numba could not write the search kernel's cache ({exc.strerror or exc}): "
                     "this process runs it compiled in memory, and a later one compiles it again\n")
                _Run.unsaved = True
    return save_overload


def _import_kernel() -> ModuleType:
    """Import the kernel module; where numba finds no place to cache it (the sources'
    folder not writable and no cache folder of the user's, as for a service's account
    without a home), in a folder of this user's own under the temporary folder, said on
    stderr, rather than not at all."""
    try:
        from ma2k_bus.search import kernel as module
        return module
    except RuntimeError as exc:
        if "no locator available" not in str(exc):
            raise
    from numba.core import config
    folder = _own_folder(Path(tempfile.gettempdir()) / f"ma2k-numba-{os.getuid()}")
    config.CACHE_DIR = str(folder)
    sys.stderr.write(f"numba cannot cache the search kernel beside its sources or in this user's cache "
                     f"folder: it is cached in {folder} (NUMBA_CACHE_DIR names another)\n")
    from ma2k_bus.search import kernel as module
    return module


def _own_folder(folder: Path) -> Path:
    """``folder``, made if need be, when it is a folder of this user's that no one else can
    write to (compiled code is loaded from it); ConfigError otherwise."""
    try:
        folder.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(folder)
    except OSError as exc:
        raise ConfigError(f"numba has no place to cache the search kernel, and {folder} cannot be made "
                          f"({exc.strerror}): set NUMBA_CACHE_DIR to a folder of your own") from None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
        raise ConfigError(f"numba has no place to cache the search kernel, and {folder} is not a folder "
                          "of this user's that only it can write to: set NUMBA_CACHE_DIR to a folder of "
                          "your own")
    return folder


def _stamp_path(module: ModuleType) -> Path:
    """The stamp that says numba's cache holds the kernel compiled for these sources, this
    numba and this processor: ma2k-kernel-<code>-<machine>-py<version>.warm in the cache
    folder of the kernel's functions."""
    import numba
    from numba.core.registry import cpu_target
    source = Path(module.__file__ or "kernel.py")
    code = hashlib.sha256(numba.__version__.encode())
    for name in ("kernel.py", "kernel_layout.py", "compiled.py"):  # the code and what warm() calls
        code.update((source.parent / name).read_bytes())
    cache = getattr(module.run_search, "_cache", None)
    # and numba's own mark of kernel.py's freshness (its content's digest; in older
    # releases its modification time and size): what numba goes by, this stamp goes by
    code.update(repr(getattr(getattr(cache, "_cache_file", None), "_source_stamp", None)).encode())
    # numba keys compiled code by the target too (triple, processor, features)
    machine = hashlib.sha256(repr(cpu_target.target_context.codegen().magic_tuple()).encode())
    folder = None
    locator = getattr(cache, "_cache_path", None)
    if isinstance(locator, str):
        folder = Path(locator)
    folder = folder or source.parent / "__pycache__"
    return folder / (f"ma2k-kernel-{code.hexdigest()[:16]}-{machine.hexdigest()[:8]}"
                     f"-py{sys.version_info[0]}{sys.version_info[1]}.warm")


def _ensure_warm(module: ModuleType, compile_all: Callable[[], None] | None = None) -> None:
    """Compile (or load) every function the search calls unless the stamp says it is done;
    then stamp it, and remove the stamps of other versions of the code (numba keeps one
    index per function and source file, so the version compiled last has overwritten the
    others' where their functions coincide: each must compile again, and say so). One
    process at a time compiles into a cache folder: another that needs the kernel then
    waits for it, says so, and loads what it compiled."""
    stamp = _stamp_path(module)
    if stamp.exists():
        return  # each function loads its compiled code from the cache when first called
    with _compile_lock(stamp.parent):
        if stamp.exists():
            return
        sys.stderr.write("compiling the search kernel, once: ")
        sys.stderr.flush()
        t0 = time.perf_counter()
        _Run.compiling = True
        try:
            (compile_all or warm)()
        finally:
            _Run.compiling = False
        kept = "not all cached" if _Run.unsaved else "cached for later runs"
        sys.stderr.write(f"{time.perf_counter() - t0:.1f} s ({kept})\n" + "".join(_Run.notes))
        _Run.notes.clear()
        sys.stderr.flush()
        code, python = stamp.name.split("-")[2], stamp.name.rsplit("-", 1)[1]
        try:
            for other in stamp.parent.glob(f"ma2k-kernel-*-{python}"):
                if other.name.split("-")[2] != code:  # another version (other machines' stay)
                    other.unlink(missing_ok=True)
            if not _Run.unsaved:  # else the cache lacks what this process compiled
                stamp.write_text("the compiled search kernel is in this cache\n")
        except OSError:
            pass  # a read-only cache: numba recompiles in memory; the line is printed again


@contextmanager
def _compile_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on the cache folder's lock file (none where it cannot be made): a
    process that has to wait for it says so, with how long it waited."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(folder / "ma2k-kernel.lock", "a")  # noqa: SIM115  (held across the yield)
    except OSError:
        yield
        return
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            sys.stderr.write("another process is compiling the search kernel; waiting for it: ")
            sys.stderr.flush()
            t0 = time.perf_counter()
            fcntl.flock(handle, fcntl.LOCK_EX)
            sys.stderr.write(f"{time.perf_counter() - t0:.1f} s\n")
            sys.stderr.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def warm() -> None:
    """Run every compiled function once on a tiny task (each model kind, a sequential search
    with the dense grid and with the hash, one guided by the guide grid, a lockstep and a
    distributed round)."""
    import numpy as np

    from ma2k_bus.search.astar import RepeatIndex, SearchConfig, search
    from ma2k_bus.search.bidirectional import BiConfig, NodeBatch, Searcher, run_lockstep
    from ma2k_bus.world.collision import CertifiedMotionValidator, CSpaceBoxes, WristCentreModel
    from ma2k_bus.arm.model import load_arm
    from ma2k_bus.world.geometry import Box, World

    boxes = CSpaceBoxes([((20, 0, 0), (24, 40, 30))])
    for tol in (None, 0):
        search((5, 5, 5), (40, 20, 10), config=SearchConfig(units_max=60, repeat_tolerance=tol), model=boxes)
    search((5, 5, 5), (40, 20, 10), config=SearchConfig(units_max=60, max_nodes=10), model=boxes,
           should_stop=lambda: None)
    search((5, 5, 5), (40, 20, 10), config=SearchConfig(units_max=60, distance="grid", guide_spacing=8),
           model=boxes)
    run_lockstep((5, 5, 5), (40, 20, 10), config=BiConfig(search=SearchConfig(units_max=60)), model=boxes)
    sx = Searcher("X", (5, 5, 5), (40, 20, 10), BiConfig(search=SearchConfig(units_max=60)), boxes)
    sy = Searcher("Y", (40, 20, 10), (5, 5, 5), BiConfig(search=SearchConfig(units_max=60)), boxes)
    sx.run_round()
    sy.run_round()
    batch = sy.take_batch()
    sx.receive(NodeBatch(batch.coords.copy(), batch.g.copy()))
    sx.half_path(sx.root_t)
    index = RepeatIndex(3, 60)
    index.insert((1, 2, 3), 0)
    index.nearest([(1, 2, 3)])
    arm = load_arm()
    wrist = WristCentreModel(arm, World(boxes=(Box(name="b", lo=(100.0, -50.0, 0.0), hi=(150.0, 50.0, 90.0)),)))
    q = np.array([[500.0, 500.0, 500.0], [520.0, 480.0, 510.0]])
    wrist.clearance(q)
    wrist.free(q)
    wrist.wrist_centres(q)
    motions = CertifiedMotionValidator(wrist)
    motions.free(q[:1], q[1:])
    motions.free(q[:1], q[1:], np.array([np.nan]), np.array([1.0]))
    motions.arcs_free(q[:1].astype(np.int64), q[1:].astype(np.int64), 7)
    motions.farthest_pass(np.array([[500, 500, 500], [507, 500, 500], [514, 493, 500]]), 7)
    from ma2k_bus.world.collision import WholeArmModel
    whole = WholeArmModel(arm, wrist.world, padding_mm=20.0)
    whole.clearance(q)
    whole.clearance_point(q[0])
    q6 = np.array([[500.0, 500.0, 500.0, 500.0, 500.0, 500.0], [520.0, 480.0, 510.0, 490.0, 510.0, 500.0]])
    whole.chains(q6)
    whole.clearance6(q6)
    whole.motions6_free(q6[:1], q6[1:])
    whole.offender6(q6[0])
    whole.offender6(q6[0], ball=True)
    whole_motions = CertifiedMotionValidator(whole)
    whole_motions.free(q[:1], q[1:])
    whole_motions.farthest_pass(np.array([[500, 500, 500], [507, 500, 500], [514, 493, 500]]), 7)
