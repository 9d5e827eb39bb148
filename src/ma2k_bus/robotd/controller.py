"""The MA2000 controller as the host sees it, and a simulator of it.

The host reaches the controller through an 8255 PPI card: 128 bytes of shared RAM at
0x00–0x7F and two latches at 0x80 (A) and 0x81 (B). :class:`ControllerLink` is that port
(the original thesis's IO8255 layer); :class:`SimulatedController` implements it, and a hardware link
can implement it later. The real layout is not public; this is the project's, documented
here and in docs/CONTROLLER.md.

Shared RAM (little-endian)::

    0x00–0x0B  references      6 × uint16, reference units 0..999 (host writes)
    0x0C–0x17  position errors 6 × int16, reference − position (controller writes)
    0x18–0x23  positions       6 × uint16, potentiometer reading in units (controller writes)
    0x24–0x29  motor powers    6 × int8, PWM duty −127..127 (controller writes)
    0x2A–0x2F  P gains         6 × uint8 (host writes; power per unit of error, /8)
    0x30–0x35  I gains         6 × uint8 (per unit·s of accumulated error, /8)
    0x36–0x3B  D gains         6 × uint8 (per unit/s of error rate, /64)
    0x3C–0x7F  reserved

Latch A at 0x80: read — bits 0–3 process inputs 1–4, bits 4–7 the code of the key held on
the teach keypad (0 = none); write — bits 0–3 process outputs 1–4.
Latch B at 0x81: read — bit 0 motors powered, bit 1 gripper closed, bit 2 front-panel
"run" switch, bit 7 the **shared-memory flag**; write — bit 0 power the motors, bit 1 close
the gripper, bit 7 written 0 hands the RAM back.

**Access protocol.** Every 20 ms the controller takes the RAM for its control cycle (the
flag reads 0), reads the references and gains, drives the motors, writes errors,
positions and powers, then releases it (the flag reads 1). The host may touch the RAM only
while the flag is 1, and hands it back by clearing the flag (writing latch B with bit 7
at 0). A RAM access while the controller holds it is a *violation*: the access is refused
(:class:`AccessViolation`) and counted, and the simulator reports it.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ma2k_bus.arm.model import ArmModel, load_arm
from ma2k_bus.errors import Ma2kError

RAM_SIZE = 128
LATCH_A, LATCH_B = 0x80, 0x81
REFS, ERRORS, POSITIONS, POWERS = 0x00, 0x0C, 0x18, 0x24
P_GAINS, I_GAINS, D_GAINS = 0x2A, 0x30, 0x36
SHARED_FLAG = 0x80       # bit 7 of latch B
TICK_S = 0.020           # the 6502's control period, every channel served each tick
CYCLE_S = 0.002          # how long in each tick the controller holds the RAM
LINEARITY = 0.0025       # potentiometer linearity, fraction of full travel
DEFAULT_GAINS = (40, 2, 4)  # P, I, D


class AccessViolation(Ma2kError):
    """The host touched the shared RAM while the controller held it."""


class ControllerLink(Protocol):
    """The host's port to the controller (the original thesis's IO8255 layer)."""

    def read_latch(self, address: int) -> int: ...
    def write_latch(self, address: int, value: int) -> None: ...
    def read_ram(self, address: int, count: int) -> bytes: ...
    def write_ram(self, address: int, data: bytes) -> None: ...
    def wait_release(self, timeout_s: float) -> bool: ...


class Clock(Protocol):
    def now(self) -> float: ...
    def sleep_until(self, t: float) -> None: ...


class VirtualClock:
    """Deterministic time for tests: it moves only when someone waits."""

    def __init__(self) -> None:
        self._t = 0.0

    def now(self) -> float:
        return self._t

    def sleep_until(self, t: float) -> None:
        if t > self._t:
            self._t = t


class RealClock:
    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)


@dataclass
class Joint:
    """The simulated state of one axis: true angle in units, PID memory, motor power."""

    position: float
    integral: float = 0.0
    last_error: float = 0.0
    power: int = 0


def _linearity_error(u: float, channel: int) -> float:
    """The potentiometer's deviation (units) at true position ``u``: a smooth, fixed curve
    per channel, at most ±0.25 % of the 0..999 travel, zero at both ends."""
    return LINEARITY * 999.0 * math.sin(math.pi * u / 999.0) * (1 if channel % 2 == 0 else -1) \
        * (0.6 + 0.4 * math.cos(channel))


class SimulatedController:
    """The MA2000 controller in software: shared RAM, latches, the 20 ms six-channel PID
    loop and a motor model that keeps to the arm's speed limits.

    With a :class:`VirtualClock` the simulation runs only as far as the host waits
    (:meth:`wait_release`, :meth:`run_for`), deterministically and faster than real time;
    with the default :class:`RealClock` :meth:`start` runs it in a thread at 50 Hz.
    """

    def __init__(self, *, arm: ArmModel | None = None, clock: Clock | None = None,
                 start_units: tuple[int, ...] | None = None) -> None:
        self.arm = arm or load_arm()
        self.clock: Clock = clock or RealClock()
        start = start_units or self.arm.park_units
        self.ram = bytearray(RAM_SIZE)
        self.joints = [Joint(position=float(u)) for u in start]
        self._max_speed = self.arm.max_speed_units_per_s()  # units/s per joint
        struct.pack_into("<6H", self.ram, REFS, *start)
        for base, gain in zip((P_GAINS, I_GAINS, D_GAINS), DEFAULT_GAINS):
            self.ram[base:base + 6] = bytes([gain] * 6)
        self.inputs = 0          # process inputs 1–4 (bits 0–3)
        self.key = 0             # keypad key code held (0 = none)
        self.run_switch = True
        self.outputs = 0
        self.motors_on = False
        self.gripper_closed = False
        self._held = False       # the controller holds the RAM right now
        self.flag = True         # latch B bit 7 as the host reads it
        self.violations = 0
        self.ticks = 0
        self.jammed: set[int] = set()  # channels whose joint cannot move (a fault to simulate)
        self._next_tick = self.clock.now()
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._write_feedback()

    # --- the port -----------------------------------------------------------------------
    def read_latch(self, address: int) -> int:
        with self._lock:
            self._catch_up()
            if address == LATCH_A:
                return (self.inputs & 0x0F) | ((self.key & 0x0F) << 4)
            if address == LATCH_B:
                return (int(self.motors_on) | int(self.gripper_closed) << 1 | int(self.run_switch) << 2
                        | (SHARED_FLAG if self.flag and not self._held else 0))
            raise ValueError(f"no latch at {address:#x}")

    def write_latch(self, address: int, value: int) -> None:
        if not 0 <= value <= 0xFF:
            raise ValueError(f"latch value {value} is not a byte")
        with self._lock:
            self._catch_up()
            if address == LATCH_A:
                self.outputs = value & 0x0F
            elif address == LATCH_B:
                self.motors_on = bool(value & 0x01)
                self.gripper_closed = bool(value & 0x02)
                if not value & SHARED_FLAG:
                    self.flag = False  # the host handed the RAM back
            else:
                raise ValueError(f"no latch at {address:#x}")

    def _check_access(self, address: int, count: int) -> None:
        if not (0 <= address and count >= 0 and address + count <= RAM_SIZE):
            raise ValueError(f"shared RAM is 0x00..0x7F, not {address:#x}+{count}")
        self._catch_up()
        if self._held or not self.flag:
            self.violations += 1
            raise AccessViolation(f"host accessed shared RAM at {address:#04x} while the controller "
                                  f"held it (violation {self.violations})")

    def read_ram(self, address: int, count: int) -> bytes:
        with self._lock:
            self._check_access(address, count)
            return bytes(self.ram[address:address + count])

    def write_ram(self, address: int, data: bytes) -> None:
        with self._lock:
            self._check_access(address, len(data))
            self.ram[address:address + len(data)] = data

    def wait_release(self, timeout_s: float = 1.0) -> bool:
        """Wait until the controller has released the RAM (the flag reads 1)."""
        end = self.clock.now() + timeout_s
        while True:
            with self._lock:
                self._catch_up()
                if self.flag and not self._held:
                    return True
                # held: released at the end of this tick's cycle; handed back: after the next
                nxt = (self._next_tick - TICK_S + CYCLE_S) if self._held else (self._next_tick + CYCLE_S)
            if self.clock.now() >= end:
                return False
            self.clock.sleep_until(min(end, nxt))

    # --- the simulation -----------------------------------------------------------------
    def run_for(self, seconds: float) -> None:
        """Let simulated time pass (virtual clock) or wait (real clock)."""
        self.clock.sleep_until(self.clock.now() + seconds)
        with self._lock:
            self._catch_up()

    def _catch_up(self) -> None:
        """Run every tick due by now (a virtual clock makes this deterministic)."""
        now = self.clock.now()
        while now >= self._next_tick:
            self._tick(self._next_tick)
            self._next_tick += TICK_S
        # inside a tick's first CYCLE_S the controller holds the RAM
        self._held = now < self._next_tick - TICK_S + CYCLE_S

    def _tick(self, t: float) -> None:
        self.ticks += 1
        self.flag = True  # after this cycle the RAM is the host's again
        refs = struct.unpack_from("<6H", self.ram, REFS)
        gains = [self.ram[b:b + 6] for b in (P_GAINS, I_GAINS, D_GAINS)]
        for i, (joint, ref) in enumerate(zip(self.joints, refs)):
            feedback = self._feedback(i)
            error = ref - feedback
            if self.motors_on:
                derivative = (error - joint.last_error) / TICK_S
                kp, ki, kd = gains[0][i] / 8.0, gains[1][i] / 8.0, gains[2][i] / 64.0
                power = kp * error + ki * joint.integral + kd * derivative
                if abs(power) < 127:  # integrate only when not saturated (no wind-up)
                    joint.integral += error * TICK_S
                joint.power = int(max(-127, min(127, round(power))))
            else:
                joint.integral, joint.power = 0.0, 0
            joint.last_error = error
            # motor model: speed proportional to power, saturating at the joint's limit
            speed = 0.0 if i in self.jammed else self._max_speed[i] * joint.power / 127.0
            joint.position = max(0.0, min(999.0, joint.position + speed * TICK_S))
        self._write_feedback()

    def _feedback(self, channel: int) -> float:
        u = self.joints[channel].position
        return u + _linearity_error(u, channel)

    def _write_feedback(self) -> None:
        refs = struct.unpack_from("<6H", self.ram, REFS)
        pos = [int(round(min(999.0, max(0.0, self._feedback(i))))) for i in range(6)]
        struct.pack_into("<6h", self.ram, ERRORS, *[r - p for r, p in zip(refs, pos)])
        struct.pack_into("<6H", self.ram, POSITIONS, *pos)
        struct.pack_into("<6b", self.ram, POWERS, *[j.power for j in self.joints])

    # --- real time ------------------------------------------------------------------------
    def start(self) -> None:
        """Run the control loop in a thread (real clock)."""
        if self._thread is not None:
            return
        self._thread = threading.Thread(target=self._loop, name="ma2000-sim", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                self._catch_up()
                nxt = self._next_tick
            self.clock.sleep_until(nxt)

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None

    @property
    def true_positions(self) -> np.ndarray:
        """The joints' true positions (units), which the host cannot see (it reads the
        potentiometers)."""
        return np.array([j.position for j in self.joints])
