"""The host's control library over a :class:`ControllerLink`, in the original thesis's layers.

- :class:`Io8255` (the original thesis's IO8255): latches, shared RAM, waiting for the controller to
  release the RAM, handing it back (clearing bit 7 of latch B). Every RAM access goes
  through :meth:`Io8255.ram`, which keeps the access protocol.
- :class:`IoRobot` (IOROBOT): references, jog increments, gripper, process outputs,
  reading references, errors, positions and motor powers; :meth:`IoRobot.events` (REVENT)
  reads both latches into one :class:`Events` record.
- :class:`Robot` (ROBOT): init, park, a point-to-point step interpolated at its RATE, a
  continuous-path step (micro-steps at a fixed interval), a whole sequence.
"""

from __future__ import annotations

import math
import struct
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ma2k_bus.arm.model import load_arm
from ma2k_bus.errors import Ma2kError, SequenceError
from ma2k_bus.robotd.controller import (D_GAINS, DEFAULT_GAINS, ERRORS, I_GAINS, LATCH_A, LATCH_B, AccessViolation,
                                        P_GAINS, POSITIONS, POWERS, REFS, SHARED_FLAG, TICK_S,
                                        Clock, ControllerLink)
from ma2k_bus.sequence import Sequence as Program
from ma2k_bus.sequence import Step

UNITS_MAX = 999
ARRIVED = 3            # units: a joint within this of its reference has arrived


class ControllerError(Ma2kError):
    """The controller did not answer as the protocol says (no release, no arrival)."""


@dataclass(frozen=True)
class Events:
    """Both latches read at once (the original thesis's REVENT)."""

    inputs: tuple[bool, bool, bool, bool]
    key: int
    motors_on: bool
    gripper_closed: bool
    run_switch: bool
    shared_flag: bool


@dataclass(frozen=True)
class Snapshot:
    """What the shared RAM says at one moment, and the gripper."""

    references: tuple[int, ...]
    errors: tuple[int, ...]
    positions: tuple[int, ...]
    powers: tuple[int, ...]
    gripper_closed: bool


class MotionRefused(Ma2kError):
    """A motion failed the checks the robot layer was given (:attr:`Robot.check_motion`)."""


class Io8255:
    """The lowest layer: the link's latches and RAM, with the access protocol kept."""

    def __init__(self, link: ControllerLink, *, release_timeout_s: float = 0.5) -> None:
        self.link = link
        self.release_timeout_s = release_timeout_s
        self._latch_b_out = 0  # what the host last asked of latch B (motors, gripper)
        # one RAM session at a time, whichever thread asks (a daemon has several)
        self._lock = threading.RLock()

    def read_latch_a(self) -> int:
        return self.link.read_latch(LATCH_A)

    def read_latch_b(self) -> int:
        return self.link.read_latch(LATCH_B)

    def write_latch_a(self, value: int) -> None:
        self.link.write_latch(LATCH_A, value)

    def write_latch_b(self, value: int) -> None:
        self._latch_b_out = value & 0x7F
        self.link.write_latch(LATCH_B, value)

    def wait_release(self) -> None:
        if not self.link.wait_release(self.release_timeout_s):
            raise ControllerError(f"the controller held the shared RAM for more than "
                                  f"{self.release_timeout_s:g} s")

    def clear_bit7(self) -> None:
        """Hand the shared RAM back to the controller."""
        self.link.write_latch(LATCH_B, self._latch_b_out & ~SHARED_FLAG)

    @contextmanager
    def ram(self) -> Iterator[_RamSession]:
        """Wait for the RAM, use it, hand it back: ``with io.ram() as r: r.read_ram(...)``.
        Thread-safe: one session at a time. An access refused because it came too late —
        the controller took the RAM back for its next cycle while this host was busy
        elsewhere (a loaded machine) — waits for the next release and is made again, once."""
        with self._lock:
            self.wait_release()
            try:
                yield _RamSession(self)
            finally:
                self.clear_bit7()


class _RamSession:
    """The shared RAM during one session of :meth:`Io8255.ram`."""

    def __init__(self, io: Io8255) -> None:
        self._io = io

    def read_ram(self, address: int, count: int) -> bytes:
        return self._again(lambda: self._io.link.read_ram(address, count))

    def write_ram(self, address: int, data: bytes) -> None:
        self._again(lambda: self._io.link.write_ram(address, data))

    def _again(self, access: Callable[[], Any]) -> Any:
        try:
            return access()
        except AccessViolation:
            self._io.wait_release()
            return access()


def _six(name: str, values: Sequence[int], lo: int = 0, hi: int = UNITS_MAX) -> tuple[int, ...]:
    out = tuple(int(v) for v in values)
    if len(out) != 6 or any(not lo <= v <= hi for v in out):
        raise ValueError(f"{name} must be 6 integers in {lo}..{hi}, not {list(values)}")
    return out


class IoRobot:
    """The I/O layer: what the host reads and writes, one protocol-abiding access each."""

    def __init__(self, io: Io8255) -> None:
        self.io = io

    def put_references(self, refs: Sequence[int]) -> None:
        data = struct.pack("<6H", *_six("references", refs))
        with self.io.ram() as r:
            r.write_ram(REFS, data)

    def increment_references(self, deltas: Sequence[int]) -> tuple[int, ...]:
        """Jog: add ``deltas`` to the references (clamped to 0..999); returns the new ones."""
        d = _six("increments", deltas, -UNITS_MAX, UNITS_MAX)
        with self.io.ram() as r:
            refs = struct.unpack("<6H", r.read_ram(REFS, 12))
            new = tuple(max(0, min(UNITS_MAX, a + b)) for a, b in zip(refs, d))
            r.write_ram(REFS, struct.pack("<6H", *new))
        return new

    def _read(self, address: int, fmt: str) -> tuple[int, ...]:
        with self.io.ram() as r:
            return struct.unpack(fmt, r.read_ram(address, struct.calcsize(fmt)))

    def references(self) -> tuple[int, ...]:
        return self._read(REFS, "<6H")

    def snapshot(self) -> Snapshot:
        """References, errors, positions and motor powers in one RAM access (the
        controller releases the RAM once a tick: four accesses would take four ticks),
        and the gripper from latch B."""
        with self.io.ram() as r:
            raw = r.read_ram(REFS, POWERS + 6 - REFS)
        refs = struct.unpack_from("<6H", raw, 0)
        errors = struct.unpack_from("<6h", raw, ERRORS - REFS)
        positions = struct.unpack_from("<6H", raw, POSITIONS - REFS)
        powers = struct.unpack_from("<6b", raw, POWERS - REFS)
        return Snapshot(references=refs, errors=errors, positions=positions, powers=powers,
                        gripper_closed=self.events().gripper_closed)

    def hold_here(self) -> tuple[int, ...]:
        """References = positions, in one RAM access: the arm stops where it is. Returns
        the positions."""
        with self.io.ram() as r:
            here = struct.unpack("<6H", r.read_ram(POSITIONS, 12))
            r.write_ram(REFS, struct.pack("<6H", *here))
        return here

    def position_errors(self) -> tuple[int, ...]:
        return self._read(ERRORS, "<6h")

    def positions(self) -> tuple[int, ...]:
        return self._read(POSITIONS, "<6H")

    def motor_powers(self) -> tuple[int, ...]:
        return self._read(POWERS, "<6b")

    def set_gains(self, p: Sequence[int], i: Sequence[int], d: Sequence[int]) -> None:
        with self.io.ram() as r:
            for base, gains in ((P_GAINS, p), (I_GAINS, i), (D_GAINS, d)):
                r.write_ram(base, bytes(_six("gains", gains, 0, 255)))

    def motors(self, on: bool) -> None:
        self.io.write_latch_b((self.io._latch_b_out & ~0x01) | int(on))

    def gripper(self, closed: bool) -> None:
        self.io.write_latch_b((self.io._latch_b_out & ~0x02) | (int(closed) << 1))

    def outputs(self, bits: int) -> None:
        if not 0 <= bits <= 0x0F:
            raise ValueError(f"process outputs are 4 bits, not {bits}")
        self.io.write_latch_a(bits)

    def events(self) -> Events:
        a, b = self.io.read_latch_a(), self.io.read_latch_b()
        return Events(inputs=tuple(bool(a >> k & 1) for k in range(4)),  # type: ignore[arg-type]
                      key=a >> 4, motors_on=bool(b & 0x01), gripper_closed=bool(b & 0x02),
                      run_switch=bool(b & 0x04), shared_flag=bool(b & SHARED_FLAG))


class Robot:
    """The robot layer: whole motions and sequences on a controller, paced by ``clock``."""

    def __init__(self, link: ControllerLink, clock: Clock, *, park: Sequence[int] = (500, 500, 167, 500, 500, 500),
                 settle_timeout_s: float = 10.0, max_speed: Sequence[float] | None = None) -> None:
        """``max_speed``: each joint's speed limit in units/s (default: the shipped arm
        model's, 45°/s major and 90°/s minor)."""
        self.io = IoRobot(Io8255(link))
        self.clock = clock
        self.park_units = _six("park", park)
        self.max_speed = tuple(max_speed) if max_speed is not None else \
            tuple(float(v) for v in load_arm().max_speed_units_per_s())
        self.settle_timeout_s = settle_timeout_s
        self._outputs = 0
        #: called with every motion's references and their interval before any is sent;
        #: raises :class:`MotionRefused` to refuse it (the daemon's safety checks)
        self.check_motion: Callable[[list[tuple[int, ...]], float], None] | None = None

    def init(self) -> tuple[int, ...]:
        """Default gains, references = where the arm is (so it does not jump), motors on."""
        here = self.io.positions()
        self.io.set_gains(*[[g] * 6 for g in DEFAULT_GAINS])
        self.io.put_references(here)
        self.io.motors(True)
        return here

    def wait_arrival(self, target: Sequence[int], tolerance: int = ARRIVED) -> tuple[int, ...]:
        """Wait (tick by tick) until every joint reads within ``tolerance`` of ``target``."""
        end = self.clock.now() + self.settle_timeout_s
        while True:
            pos = self.io.positions()
            if max(abs(p - t) for p, t in zip(pos, target)) <= tolerance:
                return pos
            if self.clock.now() > end:
                raise ControllerError(f"the arm did not reach {list(target)} within "
                                      f"{self.settle_timeout_s:g} s (at {list(pos)})")
            self.clock.sleep_until(self.clock.now() + TICK_S)

    def step_ptp(self, joints: Sequence[int], rate: int = 7) -> tuple[int, ...]:
        """A point-to-point step: the references move linearly to ``joints``, all joints
        arriving together, at ``rate``/9 of the slowest joint's speed limit."""
        if not 1 <= rate <= 9:
            raise ValueError(f"RATE must be 1..9, not {rate}")
        target = _six("joints", joints)
        start = self.io.references()
        fraction = rate / 9.0
        duration = max(abs(t - s) / (v * fraction) for s, t, v in zip(start, target, self.max_speed))
        ticks = max(1, math.ceil(duration / TICK_S))
        rows = [tuple(round(s + (t - s) * k / ticks) for s, t in zip(start, target)) for k in range(1, ticks + 1)]
        if self.check_motion is not None:
            self.check_motion(rows, TICK_S)
        t0 = self.clock.now()
        for k, ref in enumerate(rows, start=1):
            self.io.put_references(ref)
            self.clock.sleep_until(t0 + k * TICK_S)
        return self.wait_arrival(target)

    def park(self) -> tuple[int, ...]:
        return self.step_ptp(self.park_units)

    def continuous_path(self, micro_steps: np.ndarray | Sequence[Sequence[int]], *,
                        interval_s: float = 3 * TICK_S) -> tuple[int, ...]:
        """Send each micro-step as the references, one every ``interval_s``; then wait for
        the arm to arrive at the last one."""
        steps = [_six("micro-step", row) for row in np.asarray(micro_steps).tolist()]
        if self.check_motion is not None:
            self.check_motion(steps, interval_s)
        t0 = self.clock.now()
        for k, row in enumerate(steps):
            self.io.put_references(row)
            self.clock.sleep_until(t0 + (k + 1) * interval_s)
        return self.wait_arrival(steps[-1])

    # --- teaching -------------------------------------------------------------------------
    def keypad_jog(self, *, increment: int = 2, timeout_s: float = 60.0) -> list[Step]:
        """Jog with the teach keypad until its STOP key or ``timeout_s``.

        Key codes (latch A bits 4–7): 1–6 move joints 1–6 by +``increment`` each tick they
        are held, 7–12 by −``increment``; 13 toggles the gripper; 14 records the current
        references as a point-to-point step; 15 stops. Returns the recorded steps.
        """
        recorded: list[Step] = []
        gripper, last_key = False, 0
        end = self.clock.now() + timeout_s
        while self.clock.now() < end:
            key = self.io.events().key
            if key == 15:
                break
            if 1 <= key <= 12:
                joint, sign = (key - 1) % 6, 1 if key <= 6 else -1
                deltas = [0] * 6
                deltas[joint] = sign * increment
                self.io.increment_references(deltas)
            elif key != last_key and key == 13:
                gripper = not gripper
                self.io.gripper(gripper)
            elif key != last_key and key == 14:
                recorded.append(Step(joints=self.io.references(), gripper=int(gripper)))
            last_key = key
            self.clock.sleep_until(self.clock.now() + TICK_S)
        return recorded

    def teach(self, *, speed: int = 7, duration_s: float = 10.0) -> Step:
        """Lead-by-the-nose teaching: the motors are off and the arm is moved by hand; a
        micro-step is recorded whenever a joint has moved more than ``speed`` units since
        the last one. Returns the continuous-path step (its first micro-step is where the
        arm was)."""
        if not 1 <= speed <= 99:
            raise ValueError(f"the speed parameter must be 1..99 units, not {speed}")
        self.io.motors(False)
        try:
            last = self.io.positions()
            steps = [last]
            end = self.clock.now() + duration_s
            while self.clock.now() < end:
                self.clock.sleep_until(self.clock.now() + TICK_S)
                pos = self.io.positions()
                if max(abs(a - b) for a, b in zip(pos, last)) > speed:
                    # record on the path, no more than ``speed`` from the last micro-step
                    n = math.ceil(max(abs(a - b) for a, b in zip(pos, last)) / speed)
                    for k in range(1, n + 1):
                        steps.append(tuple(round(b + (a - b) * k / n) for a, b in zip(pos, last)))
                    last = pos
            if steps[-1] != self.io.positions():
                pos = self.io.positions()
                n = max(1, math.ceil(max(abs(a - b) for a, b in zip(pos, steps[-1])) / speed))
                prev = steps[-1]
                steps += [tuple(round(b + (a - b) * k / n) for a, b in zip(pos, prev)) for k in range(1, n + 1)]
        finally:
            self.io.put_references(self.io.positions())  # hold where it was left
            self.io.motors(True)
        from ma2k_bus.sequence import continuous_path_step
        return continuous_path_step(steps)

    # --- sequences ----------------------------------------------------------------------
    def run_sequence(self, program: Program, *, max_steps: int = 10_000,
                     on_step: Callable[[int], None] | None = None) -> list[int]:
        """Execute a sequence from step 0; returns the step numbers executed, in order.

        MODE 1 is a decision step: if process input INPUT is on, go to step JUMP, else on.
        MODE 2 moves to JOINTS (point to point at RATE, or along its micro-steps); MODE 3
        moves *by* JOINTS − 500 on each joint. Other modes are refused. For moves, INPUT
        (1–4) waits for that input first, OUTPUT (1–4) switches that output on afterwards,
        WAIT pauses that many seconds, GRIPPER is applied. JUMP n goes to step n (entering
        a subsequence), JUMP −1 returns after the step that entered it (outside a
        subsequence it goes on to the next step, so a program may end with its
        subsequences); subsequences do not nest. ``max_steps`` bounds the steps executed
        (a sequence may loop). ``on_step(k)`` is told after each step how many have run.
        """
        executed: list[int] = []
        index, return_to = 0, None
        steps = program.steps
        while index < len(steps):
            if len(executed) >= max_steps:
                raise SequenceError(f"more than {max_steps} steps executed: the sequence loops")
            step = steps[index]
            executed.append(index)
            nxt = index + 1
            if step.mode == 1:
                if step.input and self.io.events().inputs[step.input - 1]:
                    nxt = step.jump if step.jump > 0 else nxt
                index = nxt
                continue
            if step.mode not in (2, 3):
                raise SequenceError(f"step {index}: MODE {step.mode} is not supported (1, 2, 3 are)")
            self._move(step, index)
            if on_step is not None:
                on_step(len(executed))
            if step.jump > 0:
                if return_to is not None:
                    raise SequenceError(f"step {index}: JUMP {step.jump} inside a subsequence "
                                        "(subsequences do not nest)")
                return_to, nxt = index + 1, step.jump
            elif step.jump == -1 and return_to is not None:
                nxt, return_to = return_to, None
            index = nxt
        return executed

    def _move(self, step: Step, index: int) -> None:
        if step.input:
            end = self.clock.now() + self.settle_timeout_s
            while not self.io.events().inputs[step.input - 1]:
                if self.clock.now() > end:
                    raise ControllerError(f"step {index}: input {step.input} never came on")
                self.clock.sleep_until(self.clock.now() + TICK_S)
        if step.mode == 3:
            here = self.io.references()
            target = [max(0, min(UNITS_MAX, h + j - 500)) for h, j in zip(here, step.joints)]
        else:
            target = list(step.joints)
        if step.micro_steps and step.mode == 2:
            self.continuous_path(step.micro_steps)
        else:
            self.step_ptp(target, step.rate)
        self.io.gripper(bool(step.gripper))
        if step.output:
            self._outputs |= 1 << (step.output - 1)
            self.io.outputs(self._outputs)
        if step.wait:
            self.clock.sleep_until(self.clock.now() + step.wait)
