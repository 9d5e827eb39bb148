"""Tests of ma2k_bus.sequence: step validation, the sequence file format, atomic writes."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ma2k_bus import sequence as seqmod
from ma2k_bus.errors import SequenceError
from ma2k_bus.sequence import (
    JOINT_NAMES,
    Sequence,
    Step,
    continuous_path_step,
    dumps,
    loads,
    park_step,
    read_sequence,
    write_sequence,
)

PARK = (500, 500, 167, 500, 500, 500)
HEADER = "MA2K-SEQUENCE 1"
P2P = "RATE 7 MODE 2 INPUT 0 OUTPUT 0 WAIT 0 JUMP 0 JOINTS 500 500 167 500 500 500 GRIPPER 0"


def doc_example() -> str:
    """The example file of the module docstring (the users' format reference)."""
    doc = seqmod.__doc__
    assert doc is not None
    block = doc.split("Example file::\n\n", 1)[1].split("\n\n", 1)[0]
    return textwrap.dedent(block) + "\n"


def file(*lines: str) -> str:
    return "\n".join(lines) + "\n"


# --- strategies --------------------------------------------------------------------------

joint_refs = st.tuples(*[st.integers(0, 999)] * 6)


@st.composite
def steps(draw: st.DrawFn, n_steps: int) -> Step:
    micro = draw(st.lists(joint_refs, max_size=4).map(tuple))
    return Step(rate=draw(st.integers(1, 9)), mode=draw(st.integers(1, 9)),
                input=draw(st.integers(0, 4)), output=draw(st.integers(0, 4)),
                wait=draw(st.integers(0, 255)), jump=draw(st.integers(-1, n_steps - 1)),
                joints=micro[-1] if micro else draw(joint_refs),
                gripper=draw(st.integers(0, 1)), micro_steps=micro)


@st.composite
def sequences(draw: st.DrawFn) -> Sequence:
    n = draw(st.integers(1, 12))
    return Sequence(tuple(draw(steps(n)) for _ in range(n)))


# --- round trips -------------------------------------------------------------------------

@given(sequences())
def test_round_trip_of_random_sequences(seq: Sequence) -> None:
    text = dumps(seq)
    assert loads(text) == seq
    assert dumps(loads(text)) == text  # the written form is canonical


def test_docstring_example_parses_and_is_canonical() -> None:
    text = doc_example()
    seq = loads(text)
    assert len(seq.steps) == 4
    assert seq.steps[2].micro_steps[0] == (400, 430, 203, 500, 500, 500)
    assert seq.steps[2].joints == (700, 450, 210, 500, 500, 500)
    assert seq.steps[3].jump == 1
    assert dumps(seq) == text.split("\n", 1)[1]  # everything but the comment line


def test_dumps_exact_text() -> None:
    seq = Sequence((park_step(PARK),
                    continuous_path_step([(1, 2, 3, 4, 5, 6), (10, 20, 30, 40, 50, 60)],
                                         gripper=1, wait=12, jump=-1)))
    assert dumps(seq) == file(
        HEADER,
        "STEP 0   RATE 7 MODE 2 INPUT 0 OUTPUT 0 WAIT   0 JUMP  0 "
        "JOINTS 500 500 167 500 500 500 GRIPPER 0",
        "STEP 1   RATE 7 MODE 2 INPUT 0 OUTPUT 0 WAIT  12 JUMP -1 "
        "JOINTS  10  20  30  40  50  60 GRIPPER 1 MICROSTEPS 2",
        "  M   1   2   3   4   5   6",
        "  M  10  20  30  40  50  60",
        "END")


def test_loads_accepts_comments_blank_lines_any_field_order_tabs_and_crlf() -> None:
    text = ("\r\n# leading comment\r\n\r\n  MA2K-SEQUENCE 1  # header\r\n"
            "STEP 0\tGRIPPER 1 JOINTS 1 2 3 4 5 6 JUMP 0 WAIT 9 OUTPUT 4 INPUT 3 MODE 5 RATE 1\r\n"
            "# between steps\r\nEND # done\r\n# trailing comment\r\n")
    assert loads(text) == Sequence((Step(rate=1, mode=5, input=3, output=4, wait=9, jump=0,
                                         joints=(1, 2, 3, 4, 5, 6), gripper=1),))


def test_write_then_read(tmp_path: Path) -> None:
    seq = loads(doc_example())
    path = tmp_path / "demo.ma2kseq"
    write_sequence(path, seq)
    assert read_sequence(path) == seq
    assert path.read_text(encoding="ascii") == dumps(seq)
    assert [p.name for p in tmp_path.iterdir()] == ["demo.ma2kseq"]  # no temp file left


def test_failed_write_keeps_old_file_and_leaves_no_temp(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "demo.ma2kseq"
    path.write_text("old contents")

    def broken_replace(src: object, dst: object) -> None:
        raise OSError("disk on fire")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk on fire"):
        write_sequence(path, Sequence((park_step(PARK),)))
    assert path.read_text() == "old contents"
    assert [p.name for p in tmp_path.iterdir()] == ["demo.ma2kseq"]


def test_read_sequence_rejects_non_ascii_bytes_with_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.ma2kseq"
    path.write_bytes(file(HEADER, f"STEP 0 {P2P}", "END").encode().replace(
        b"END", b"# caf\xc3\xa9\nEND"))
    with pytest.raises(SequenceError, match="non-ASCII") as info:
        read_sequence(path)
    assert info.value.line == 3


# --- step validation ---------------------------------------------------------------------

FIELD_RANGES = [("rate", 1, 9), ("mode", 1, 9), ("input", 0, 4), ("output", 0, 4),
                ("wait", 0, 255), ("gripper", 0, 1)]


@pytest.mark.parametrize("field,lo,hi", FIELD_RANGES)
@pytest.mark.parametrize("side", ["below", "above"])
def test_control_field_out_of_range(field: str, lo: int, hi: int, side: str) -> None:
    value = lo - 1 if side == "below" else hi + 1
    with pytest.raises(SequenceError) as info:
        Step(joints=PARK, **{field: value})
    assert str(info.value) == f"{field.upper()} {value} is outside {lo}–{hi}"
    assert info.value.line is None


@pytest.mark.parametrize("field,lo,hi", FIELD_RANGES + [("jump", -1, 0)])
def test_control_field_bounds_accepted(field: str, lo: int, hi: int) -> None:
    assert getattr(Step(joints=PARK, **{field: lo}), field) == lo
    assert getattr(Step(joints=PARK, **{field: hi}), field) == hi


def test_jump_below_minus_one_rejected() -> None:
    with pytest.raises(SequenceError) as info:
        Step(joints=PARK, jump=-2)
    assert str(info.value) == "JUMP -2 is below -1"


@pytest.mark.parametrize("index,joint", list(enumerate(JOINT_NAMES)))
@pytest.mark.parametrize("value", [-1, 1000])
def test_joint_out_of_range(index: int, joint: str, value: int) -> None:
    joints = list(PARK)
    joints[index] = value
    with pytest.raises(SequenceError) as info:
        Step(joints=tuple(joints))
    assert str(info.value) == f"JOINTS {joint} {value} is outside 0–999"


@pytest.mark.parametrize("index,joint", list(enumerate(JOINT_NAMES)))
@pytest.mark.parametrize("value", [-1, 1000])
def test_micro_step_joint_out_of_range(index: int, joint: str, value: int) -> None:
    bad = list(PARK)
    bad[index] = value
    with pytest.raises(SequenceError) as info:
        continuous_path_step([PARK, tuple(bad), PARK])
    assert str(info.value) == f"micro-step 2 of 3 {joint} {value} is outside 0–999"


@pytest.mark.parametrize("field", [f for f, _, _ in FIELD_RANGES] + ["jump"])
@pytest.mark.parametrize("value,type_name", [(True, "bool"), (False, "bool"),
                                             (7.0, "float"), ("7", "str"), (None, "NoneType")])
def test_control_field_non_integer_rejected(field: str, value: object, type_name: str) -> None:
    with pytest.raises(SequenceError) as info:
        Step(joints=PARK, **{field: value})
    assert str(info.value) == f"{field.upper()} must be an integer, got {type_name} {value!r}"


@pytest.mark.parametrize("value", [True, 500.0])
def test_joint_non_integer_rejected(value: object) -> None:
    with pytest.raises(SequenceError, match=r"^JOINTS shoulder must be an integer, got "):
        Step(joints=(500, value, 167, 500, 500, 500))
    with pytest.raises(SequenceError, match=r"^micro-step 1 of 1 shoulder must be an integer"):
        continuous_path_step([(500, value, 167, 500, 500, 500)])


@pytest.mark.parametrize("joints", [PARK[:5], PARK + (500,)])
def test_joints_need_six_values(joints: tuple[int, ...]) -> None:
    with pytest.raises(SequenceError, match=rf"^JOINTS needs 6 joint references .* got {len(joints)}$"):
        Step(joints=joints)


def test_joints_must_be_a_sequence() -> None:
    with pytest.raises(SequenceError, match="^JOINTS must be a sequence, got str$"):
        Step(joints="500500")  # type: ignore[arg-type]


def test_numpy_integers_are_accepted_and_stored_as_int() -> None:
    micro = np.array([[1, 2, 3, 4, 5, 6], [7, 8, 9, 10, 11, 12]], dtype=np.int64)
    step = continuous_path_step(micro, rate=np.int32(3))  # type: ignore[arg-type]
    assert step.micro_steps == ((1, 2, 3, 4, 5, 6), (7, 8, 9, 10, 11, 12))
    assert all(type(v) is int for m in step.micro_steps for v in m)
    assert type(step.rate) is int and step.rate == 3


def test_lists_are_stored_as_tuples_and_steps_hash() -> None:
    step = Step(joints=list(PARK), micro_steps=[list(PARK)])  # type: ignore[arg-type]
    assert step.joints == PARK and step.micro_steps == (PARK,)
    assert hash(step) == hash(Step(joints=PARK, micro_steps=(PARK,)))


def test_continuous_path_joints_must_equal_last_micro_step() -> None:
    with pytest.raises(SequenceError, match="differ from the last micro-step"):
        Step(joints=PARK, micro_steps=((1, 2, 3, 4, 5, 6),))


def test_continuous_path_step_helper() -> None:
    step = continuous_path_step([(1, 2, 3, 4, 5, 6), PARK], rate=9, gripper=1, output=2)
    assert step.joints == PARK
    assert step.is_continuous_path
    assert (step.rate, step.gripper, step.output, step.mode) == (9, 1, 2, 2)
    with pytest.raises(SequenceError, match="at least one micro-step"):
        continuous_path_step([])


def test_park_step_has_defaults() -> None:
    assert park_step(PARK) == Step(rate=7, mode=2, input=0, output=0, wait=0, jump=0,
                                   joints=PARK, gripper=0, micro_steps=())
    assert not park_step(PARK).is_continuous_path


def test_step_is_keyword_only_and_frozen() -> None:
    with pytest.raises(TypeError):
        Step(7, 2, 0, 0, 0, 0, PARK, 0)  # type: ignore[misc]
    with pytest.raises(AttributeError):
        park_step(PARK).rate = 9  # type: ignore[misc]


# --- sequence validation -----------------------------------------------------------------

def test_sequence_needs_a_step() -> None:
    with pytest.raises(SequenceError, match="at least one step"):
        Sequence(())


def test_sequence_rejects_jump_to_missing_step() -> None:
    with pytest.raises(SequenceError) as info:
        Sequence((park_step(PARK), Step(joints=PARK, jump=2)))
    assert str(info.value) == "step 1: JUMP 2 is outside -1–1"


def test_sequence_accepts_jump_to_last_step_and_return() -> None:
    seq = Sequence([park_step(PARK), Step(joints=PARK, jump=-1), Step(joints=PARK, jump=2)])
    assert isinstance(seq.steps, tuple)
    assert [s.jump for s in seq.steps] == [0, -1, 2]


def test_sequence_rejects_non_step() -> None:
    with pytest.raises(SequenceError, match="^step 1 must be a Step, got dict$"):
        Sequence((park_step(PARK), {"joints": PARK}))  # type: ignore[arg-type]


# --- malformed files ---------------------------------------------------------------------

S0 = f"STEP 0 {P2P}"
CP1 = "RATE 7 MODE 2 INPUT 0 OUTPUT 0 WAIT 0 JUMP 0 JOINTS 1 2 3 4 5 6 GRIPPER 0 MICROSTEPS 2"
M = "M 500 500 167 500 500 500"
M_LAST = "M 1 2 3 4 5 6"

MALFORMED = {
    "empty file": ("", 1, "expected the header 'MA2K-SEQUENCE 1'"),
    "missing header": (file("# c", S0, "END"), 2, "expected the header"),
    "header without version": (file("MA2K-SEQUENCE", S0, "END"), 1, "expected the header"),
    "bad version": (file("MA2K-SEQUENCE 2", S0, "END"), 1, "unsupported format version '2'"),
    "unknown line keyword": (file(HEADER, S0, "STPE 1", "END"), 3, "unknown keyword 'STPE'"),
    "unknown field keyword": (file(HEADER, S0 + " SPEED 3", "END"), 2, "unknown keyword 'SPEED'"),
    "lower-case keyword": (file(HEADER, S0.replace("RATE", "rate"), "END"), 2,
                           "unknown keyword 'rate'"),
    "value before keyword": (file(HEADER, "STEP 0 7 " + P2P, "END"), 2, "unknown keyword '7'"),
    "missing field": (file(HEADER, S0.replace("WAIT 0 ", ""), "END"), 2, "STEP 0 is missing WAIT"),
    "duplicate field": (file(HEADER, S0 + " RATE 3", "END"), 2, "RATE appears twice"),
    "too few joints": (file(HEADER, S0.replace("167 ", ""), "END"), 2,
                       "JOINTS takes 6 values, found 5"),
    "two values": (file(HEADER, S0.replace("RATE 7", "RATE 7 7"), "END"), 2,
                   "RATE takes 1 value, found 2"),
    "missing value": (file(HEADER, S0.replace("RATE 7", "RATE"), "END"), 2,
                      "RATE takes 1 value, found 0"),
    "non-integer value": (file(HEADER, S0.replace("WAIT 0", "WAIT 1.5"), "END"), 2,
                          "WAIT value '1.5' is not an integer"),
    "plus sign": (file(HEADER, S0.replace("WAIT 0", "WAIT +1"), "END"), 2,
                  "WAIT value '+1' is not an integer"),
    "non-integer step number": (file(HEADER, "STEP x " + P2P, "END"), 2,
                                "STEP value 'x' is not an integer"),
    "out of range": (file(HEADER, S0.replace("RATE 7", "RATE 12"), "END"), 2,
                     "RATE 12 is outside 1–9"),
    "joint out of range": (file(HEADER, S0.replace("167", "1000"), "END"), 2,
                           "JOINTS elbow 1000 is outside 0–999"),
    "first step not 0": (file(HEADER, "STEP 1 " + P2P, "END"), 2, "expected STEP 0, found STEP 1"),
    "step skipped": (file(HEADER, S0, "STEP 2 " + P2P, "END"), 3, "expected STEP 1, found STEP 2"),
    "step repeated": (file(HEADER, S0, "STEP 0 " + P2P, "END"), 3, "expected STEP 1, found STEP 0"),
    "too few micro-steps before STEP": (file(HEADER, S0, "STEP 1 " + CP1, M_LAST, "STEP 2 " + P2P,
                                             "END"), 5,
                                        "step 1 declares MICROSTEPS 2 but only 1 M line(s) follow"),
    "too few micro-steps before END": (file(HEADER, S0, "STEP 1 " + CP1, "# c", M_LAST, "END"), 6,
                                       "declares MICROSTEPS 2 but only 1 M line(s) follow"),
    "micro-steps cut off by end of file": (file(HEADER, S0, "STEP 1 " + CP1, M, "", "# c"), 6,
                                           "declares MICROSTEPS 2 but only 1 M line(s) follow"),
    "too many micro-steps": (file(HEADER, S0, "STEP 1 " + CP1, M, M_LAST, M_LAST, "END"), 6,
                             "unexpected M line: step 1 declares 2 micro-steps"),
    "micro-step after point-to-point step": (file(HEADER, S0, M, "END"), 3,
                                             "unexpected M line: step 0 declares no micro-steps"),
    "micro-step before any step": (file(HEADER, M, "END"), 2, "before the first STEP"),
    "zero micro-steps": (file(HEADER, S0 + " MICROSTEPS 0", "END"), 2, "MICROSTEPS 0 is below 1"),
    "micro-step with five values": (file(HEADER, S0, "STEP 1 " + CP1, M, "M 1 2 3 4 5", "END"), 5,
                                    "M takes 6 values, found 5"),
    "micro-step out of range": (file(HEADER, S0, "STEP 1 " + CP1, M.replace("167", "-3"), M_LAST,
                                     "END"), 4, "micro-step 1 of 2 elbow -3 is outside 0–999"),
    "joints differ from last micro-step": (file(HEADER, S0, "STEP 1 " + CP1, M_LAST, M, "END"), 3,
                                           "differ from the last micro-step"),
    "jump to missing step": (file(HEADER, S0, "STEP 1 " + P2P.replace("JUMP 0", "JUMP 2"), "END"),
                             3, "step 1: JUMP 2 is outside -1–1"),
    "no steps": (file(HEADER, "# nothing", "END"), 3, "at least one step"),
    "missing END": (file(HEADER, S0, "", "# c"), 4, "missing END"),
    "missing END, no final newline": (HEADER + "\n" + S0, 2, "missing END"),
    "END with a value": (file(HEADER, S0, "END 1"), 3, "END takes no values"),
    "trailing garbage": (file(HEADER, S0, "END", "", "STEP 1 " + P2P), 5,
                         "unexpected content after END"),
    "non-ASCII": (file(HEADER, S0 + " # café", "END"), 2, "non-ASCII character"),
}


@pytest.mark.parametrize("text,line,message", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_file(text: str, line: int, message: str) -> None:
    with pytest.raises(SequenceError) as info:
        loads(text)
    assert info.value.line == line
    assert message in str(info.value)
    assert str(info.value).startswith(f"line {line}: ")


def test_written_file_has_ordinary_permissions(tmp_path) -> None:
    import os
    import stat
    from ma2k_bus.sequence import Sequence, park_step, write_sequence
    path = tmp_path / "p.ma2kseq"
    write_sequence(path, Sequence(steps=(park_step((500, 500, 167, 500, 500, 500)),)))
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_writing_never_touches_the_process_umask(tmp_path, monkeypatch) -> None:
    # os.umask sets as it reads: another thread creating a file meanwhile would get 0
    import os
    from ma2k_bus.sequence import Sequence, park_step, write_sequence

    def no_umask(mask: int) -> int:
        raise AssertionError("write_sequence changed the umask")

    monkeypatch.setattr(os, "umask", no_umask)
    path = tmp_path / "q.ma2kseq"
    write_sequence(path, Sequence(steps=(park_step((500, 500, 167, 500, 500, 500)),)))
    assert path.exists() and [p.name for p in tmp_path.iterdir()] == ["q.ma2kseq"]
