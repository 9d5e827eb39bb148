"""MA2000 sequences: validated steps and the ``.ma2kseq`` ASCII file format.

A sequence is a list of steps; step 0 is the park position. Every step has six control
fields and seven position fields:

=========  =======  =========================================================
field      range    meaning
=========  =======  =========================================================
RATE       1–9      speed; 9 fastest, 1 for fine control (default 7)
MODE       1–9      step mode: decision step, absolute move, ... (default 2)
INPUT      0–4      process input terminal to test; 0 = none (default 0)
OUTPUT     0–4      process output terminal to set; 0 = none (default 0)
WAIT       0–255    seconds to wait (default 0)
JUMP       -1…n-1   0 = go on to the next step, k >= 1 = go to step k,
                    -1 = return from a subsequence (default 0)
JOINTS     0–999    six joint references: waist shoulder elbow pitch yaw roll
GRIPPER    0–1      1 closed, 0 open (default 0)
=========  =======  =========================================================

A *point-to-point* step has no micro-steps: the controller interpolates to ``JOINTS``.
A *continuous-path* step carries one or more micro-steps, each six joint references
0–999; its ``JOINTS`` are its last micro-step.

File format, version 1
----------------------

The file is ASCII text made of lines separated by ``\\n`` (a ``\\r`` before it is
ignored). On every line, ``#`` starts a comment that runs to the end of the line; a line
that is empty once its comment is removed is ignored wherever it appears. Tokens are
separated by spaces or tabs; leading and trailing whitespace is ignored. Keywords are
upper case and case-sensitive. Integers are written in decimal as ``-?[0-9]+``.

The remaining lines, in this order, are:

1. The header ``MA2K-SEQUENCE 1``: the magic word and the format version.
2. One ``STEP`` line per step, numbered 0, 1, 2, ... in order (at least step 0)::

       STEP <n> RATE <r> MODE <m> INPUT <i> OUTPUT <o> WAIT <w> JUMP <j>
                JOINTS <waist> <shoulder> <elbow> <pitch> <yaw> <roll> GRIPPER <g>
                [MICROSTEPS <count>]

   (all on one line). After ``STEP <n>`` come keyword/value groups: ``JOINTS`` takes six
   integers, every other keyword one. The groups may come in any order but each appears
   at most once; all are required except ``MICROSTEPS``, which marks a continuous-path
   step and declares how many micro-steps (at least 1) follow.
3. After a ``STEP`` line with ``MICROSTEPS <count>``, exactly ``count`` micro-step lines
   ``M <waist> <shoulder> <elbow> <pitch> <yaw> <roll>``, in order. The step's ``JOINTS``
   must equal its last micro-step.
4. The line ``END``. Nothing but comments and blank lines may follow it.

:func:`dumps` writes the canonical form: no comments, groups in the order above, numbers
right-aligned in fixed-width columns (so a change to one step changes one line), micro-step
lines indented by two spaces, and a final newline. Example file::

    # pick at the left, carry along a continuous path to the right, park, repeat
    MA2K-SEQUENCE 1
    STEP 0   RATE 7 MODE 2 INPUT 0 OUTPUT 0 WAIT   0 JUMP  0 JOINTS 500 500 167 500 500 500 GRIPPER 0
    STEP 1   RATE 5 MODE 2 INPUT 1 OUTPUT 0 WAIT   2 JUMP  0 JOINTS 300 420 200 500 500 500 GRIPPER 1
    STEP 2   RATE 7 MODE 2 INPUT 0 OUTPUT 2 WAIT   0 JUMP  0 JOINTS 700 450 210 500 500 500 GRIPPER 1 MICROSTEPS 3
      M 400 430 203 500 500 500
      M 550 440 206 500 500 500
      M 700 450 210 500 500 500
    STEP 3   RATE 7 MODE 2 INPUT 0 OUTPUT 0 WAIT   0 JUMP  1 JOINTS 500 500 167 500 500 500 GRIPPER 0
    END

Any violation (bad header or version, unknown keyword, missing or repeated field, wrong
number of values, non-integer, value out of range, step numbers out of order, wrong number
of micro-steps, a JUMP to a step that does not exist, no ``END``, content after ``END``)
raises :class:`~ma2k_bus.errors.SequenceError` with ``line`` set to the 1-based line.
"""

from __future__ import annotations

import numbers
import os
import re
import secrets
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ma2k_bus.errors import SequenceError

__all__ = [
    "FORMAT_VERSION", "JOINT_NAMES", "Sequence", "Step",
    "continuous_path_step", "dumps", "loads", "park_step", "read_sequence", "write_sequence",
]

FORMAT_VERSION = 1
"""The version of the file format :func:`dumps` writes and :func:`loads` reads."""

JOINT_NAMES = ("waist", "shoulder", "elbow", "pitch", "yaw", "roll")
"""The six joint references of ``JOINTS`` and of a micro-step, in file order."""

_MAGIC = "MA2K-SEQUENCE"
_JOINT_RANGE = (0, 999)
# Step attribute -> allowed (min, max); max None = no upper bound at step level (JUMP's
# upper bound depends on the sequence and is checked by Sequence).
_CONTROL_RANGES: dict[str, tuple[int, int | None]] = {
    "rate": (1, 9), "mode": (1, 9), "input": (0, 4), "output": (0, 4),
    "wait": (0, 255), "jump": (-1, None), "gripper": (0, 1),
}
# STEP-line keyword -> number of values it takes.
_ARITY = {"RATE": 1, "MODE": 1, "INPUT": 1, "OUTPUT": 1, "WAIT": 1, "JUMP": 1,
          "JOINTS": len(JOINT_NAMES), "GRIPPER": 1, "MICROSTEPS": 1}
_INT = re.compile(r"-?[0-9]+")


def _check_int(name: str, value: object, lo: int, hi: int | None,
               *, line: int | None = None) -> int:
    """Return ``value`` as an ``int`` if it is an integer (not a bool) in ``lo``–``hi``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise SequenceError(f"{name} must be an integer, got {type(value).__name__} {value!r}",
                            line=line)
    if hi is None and value < lo:
        raise SequenceError(f"{name} {value} is below {lo}", line=line)
    if hi is not None and not lo <= value <= hi:
        raise SequenceError(f"{name} {value} is outside {lo}–{hi}", line=line)
    return int(value)


def _as_tuple(name: str, values: object) -> tuple[object, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise SequenceError(f"{name} must be a sequence, got {type(values).__name__}")
    return tuple(values)


def _check_joints(name: str, values: object) -> tuple[int, ...]:
    items = _as_tuple(name, values)
    if len(items) != len(JOINT_NAMES):
        raise SequenceError(f"{name} needs {len(JOINT_NAMES)} joint references "
                            f"({' '.join(JOINT_NAMES)}), got {len(items)}")
    return tuple(_check_int(f"{name} {joint}", v, *_JOINT_RANGE)
                 for joint, v in zip(JOINT_NAMES, items))


@dataclass(frozen=True, kw_only=True)
class Step:
    """One step of a sequence; every field is validated on construction.

    Integer fields accept any integer type (e.g. numpy integers) except bool and are
    stored as ``int``; ``joints`` and ``micro_steps`` accept any iterables and are stored
    as tuples. ``micro_steps`` is empty for a point-to-point step; for a continuous-path
    step ``joints`` must equal ``micro_steps[-1]``. Raises
    :class:`~ma2k_bus.errors.SequenceError` naming the field, its value and its range.
    """

    rate: int = 7
    mode: int = 2
    input: int = 0
    output: int = 0
    wait: int = 0
    jump: int = 0
    joints: tuple[int, ...]
    gripper: int = 0
    micro_steps: tuple[tuple[int, ...], ...] = ()

    def __post_init__(self) -> None:
        for name, (lo, hi) in _CONTROL_RANGES.items():
            object.__setattr__(self, name, _check_int(name.upper(), getattr(self, name), lo, hi))
        items = _as_tuple("micro_steps", self.micro_steps)
        micro = tuple(_check_joints(f"micro-step {k} of {len(items)}", m)
                      for k, m in enumerate(items, 1))
        object.__setattr__(self, "micro_steps", micro)
        object.__setattr__(self, "joints", _check_joints("JOINTS", self.joints))
        if micro and self.joints != micro[-1]:
            raise SequenceError(f"JOINTS {self.joints} differ from the last micro-step "
                                f"{micro[-1]}; a continuous-path step ends at its last micro-step")

    @property
    def is_continuous_path(self) -> bool:
        """True if the step carries micro-steps."""
        return bool(self.micro_steps)


def _check_steps(steps: tuple[object, ...], lines: list[int] | None = None) -> None:
    """Check a sequence's steps; ``lines[i]`` is step i's file line, if known."""
    if not steps:
        raise SequenceError("a sequence needs at least one step (step 0, the park position)")
    for i, step in enumerate(steps):
        if not isinstance(step, Step):
            raise SequenceError(f"step {i} must be a Step, got {type(step).__name__}")
        _check_int(f"step {i}: JUMP", step.jump, -1, len(steps) - 1,
                   line=lines[i] if lines else None)


@dataclass(frozen=True)
class Sequence:
    """A validated sequence: step 0 is the park position.

    ``steps`` accepts any iterable of :class:`Step` and is stored as a tuple. There must
    be at least one step and every JUMP must lie in -1 … ``len(steps) - 1`` (a JUMP
    k >= 1 names an existing step). Raises :class:`~ma2k_bus.errors.SequenceError`.
    """

    steps: tuple[Step, ...]

    def __post_init__(self) -> None:
        steps = _as_tuple("steps", self.steps)
        _check_steps(steps)
        object.__setattr__(self, "steps", steps)


def park_step(joints: Iterable[int]) -> Step:
    """Step 0: a point-to-point move to the park position ``joints``, all else default."""
    return Step(joints=tuple(joints))


def continuous_path_step(micro_steps: Iterable[Iterable[int]], *, rate: int = 7,
                         mode: int = 2, input: int = 0, output: int = 0, wait: int = 0,
                         jump: int = 0, gripper: int = 0) -> Step:
    """A continuous-path step through ``micro_steps`` (at least one), ending at the last."""
    micro = tuple(tuple(m) for m in micro_steps)
    if not micro:
        raise SequenceError("a continuous-path step needs at least one micro-step")
    return Step(rate=rate, mode=mode, input=input, output=output, wait=wait, jump=jump,
                joints=micro[-1], gripper=gripper, micro_steps=micro)


def _row(values: Iterable[int]) -> str:
    return " ".join(f"{v:3d}" for v in values)


def dumps(seq: Sequence) -> str:
    """The canonical file text of ``seq`` (see the module docstring); ends with a newline."""
    out = [f"{_MAGIC} {FORMAT_VERSION}"]
    for i, s in enumerate(seq.steps):
        line = (f"STEP {i:<3} RATE {s.rate} MODE {s.mode} INPUT {s.input} OUTPUT {s.output} "
                f"WAIT {s.wait:3d} JUMP {s.jump:2d} JOINTS {_row(s.joints)} GRIPPER {s.gripper}")
        out.append(line + (f" MICROSTEPS {len(s.micro_steps)}" if s.micro_steps else ""))
        out.extend(f"  M {_row(m)}" for m in s.micro_steps)
    out.append("END")
    return "\n".join(out) + "\n"


@contextmanager
def _at(line: int) -> Iterator[None]:
    """Attach ``line`` to a SequenceError raised without one."""
    try:
        yield
    except SequenceError as exc:
        if exc.line is not None:
            raise
        raise SequenceError(str(exc), line=line) from None


def _ints(keyword: str, tokens: list[str], count: int, line: int) -> tuple[int, ...]:
    if len(tokens) != count:
        raise SequenceError(f"{keyword} takes {count} value{'s' * (count != 1)}, "
                            f"found {len(tokens)}", line=line)
    for t in tokens:
        if not _INT.fullmatch(t):
            raise SequenceError(f"{keyword} value {t!r} is not an integer", line=line)
    return tuple(int(t) for t in tokens)


def _parse_step_line(tokens: list[str], index: int, line: int) -> dict[str, tuple[int, ...]]:
    """The keyword -> values groups of a STEP line, checked for number, names and arity."""
    (number,) = _ints("STEP", tokens[1:2], 1, line)
    if number != index:
        raise SequenceError(f"steps must be numbered 0, 1, 2, ... in order: expected "
                            f"STEP {index}, found STEP {number}", line=line)
    fields: dict[str, tuple[int, ...]] = {}
    pos = 2
    while pos < len(tokens):
        keyword = tokens[pos]
        if keyword not in _ARITY:
            raise SequenceError(f"unknown keyword {keyword!r}; a STEP line takes "
                                f"{', '.join(_ARITY)}", line=line)
        if keyword in fields:
            raise SequenceError(f"{keyword} appears twice", line=line)
        end = pos + 1
        while end < len(tokens) and not tokens[end][0].isalpha():  # values up to next word
            end += 1
        fields[keyword] = _ints(keyword, tokens[pos + 1:end], _ARITY[keyword], line)
        pos = end
    missing = [k for k in _ARITY if k != "MICROSTEPS" and k not in fields]
    if missing:
        raise SequenceError(f"STEP {index} is missing {', '.join(missing)}", line=line)
    return fields


def loads(text: str) -> Sequence:
    """Parse file text in the format of the module docstring.

    Raises :class:`~ma2k_bus.errors.SequenceError` with ``line`` set on any error.
    """
    raw_lines = text.split("\n")
    last_line = max(1, len(raw_lines) - int(text.endswith("\n")))
    lines: list[tuple[int, list[str]]] = []
    for number, raw in enumerate(raw_lines, 1):
        if not raw.isascii():
            raise SequenceError("non-ASCII character (the format is ASCII)", line=number)
        if tokens := raw.split("#", 1)[0].split():
            lines.append((number, tokens))
    it = iter(lines)

    number, tokens = next(it, (last_line, []))
    if tokens[:1] != [_MAGIC] or len(tokens) != 2:
        raise SequenceError(f"expected the header '{_MAGIC} {FORMAT_VERSION}', "
                            f"found {' '.join(tokens)!r}", line=number)
    if tokens[1] != str(FORMAT_VERSION):
        raise SequenceError(f"unsupported format version {tokens[1]!r} "
                            f"(this library reads version {FORMAT_VERSION})", line=number)

    steps: list[Step] = []
    step_lines: list[int] = []
    for number, tokens in it:
        if tokens[0] == "END":
            if len(tokens) > 1:
                raise SequenceError(f"END takes no values, found {' '.join(tokens[1:])!r}",
                                    line=number)
            end_line = number
            break
        if tokens[0] == "M":
            where = (f"step {len(steps) - 1} declares {len(steps[-1].micro_steps) or 'no'} "
                     f"micro-steps" if steps else "it comes before the first STEP")
            raise SequenceError(f"unexpected M line: {where}", line=number)
        if tokens[0] != "STEP":
            raise SequenceError(f"unknown keyword {tokens[0]!r}; expected STEP, M or END",
                                line=number)
        fields = _parse_step_line(tokens, len(steps), number)
        count = 0
        if "MICROSTEPS" in fields:
            count = _check_int("MICROSTEPS", fields["MICROSTEPS"][0], 1, None, line=number)
        micro: list[tuple[int, ...]] = []
        for k in range(1, count + 1):
            m_number, m_tokens = next(it, (last_line, []))
            if m_tokens[:1] != ["M"]:
                raise SequenceError(f"step {len(steps)} declares MICROSTEPS {count} but only "
                                    f"{k - 1} M line(s) follow", line=m_number)
            with _at(m_number):
                micro.append(_check_joints(f"micro-step {k} of {count}",
                                           _ints("M", m_tokens[1:], len(JOINT_NAMES), m_number)))
        with _at(number):
            steps.append(Step(**{k.lower(): v[0] for k, v in fields.items()
                                 if k not in ("JOINTS", "MICROSTEPS")},
                              joints=fields["JOINTS"], micro_steps=tuple(micro)))
        step_lines.append(number)
    else:
        raise SequenceError("missing END at end of file", line=last_line)

    if (extra := next(it, None)) is not None:
        raise SequenceError(f"unexpected content after END: {' '.join(extra[1])!r}",
                            line=extra[0])
    with _at(end_line):  # an empty sequence is reported at END
        _check_steps(tuple(steps), step_lines)
    return Sequence(tuple(steps))


def write_sequence(path: str | os.PathLike[str], seq: Sequence) -> None:
    """Write ``seq`` to ``path`` atomically: the file is either replaced whole or untouched.

    The text goes to a temporary file in the same directory, is flushed to disk, then
    renamed over ``path`` with :func:`os.replace`; on failure the temporary file is removed.
    """
    path = Path(path)
    text = dumps(seq)
    fd, tmp = _new_temp(path)
    try:
        with os.fdopen(fd, "w", encoding="ascii", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _new_temp(path: Path) -> tuple[int, Path]:
    """A new, exclusive temporary file beside ``path``, created 0666 so that the process's
    umask applies as to any new file (mkstemp's would be private, 0600; reading the umask
    to widen it would race with other threads)."""
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


def read_sequence(path: str | os.PathLike[str]) -> Sequence:
    """Read a sequence file; format errors raise SequenceError, I/O errors OSError."""
    return loads(Path(path).read_bytes().decode("ascii", errors="replace"))
