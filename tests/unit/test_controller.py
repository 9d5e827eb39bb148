"""The controller simulator: layout, access protocol, PID and motor model on a virtual clock."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from ma2k_bus.robotd.controller import (CYCLE_S, LATCH_A, LATCH_B, POSITIONS, POWERS, REFS, SHARED_FLAG,
                                        TICK_S, AccessViolation, SimulatedController, VirtualClock)


def sim(**kw) -> SimulatedController:
    return SimulatedController(clock=VirtualClock(), **kw)


def host_write_refs(c: SimulatedController, refs) -> None:
    assert c.wait_release(1.0)
    c.write_ram(REFS, struct.pack("<6H", *refs))
    c.write_latch(LATCH_B, c.read_latch(LATCH_B) & 0x03)  # hand the RAM back, keep power/gripper


def host_read_positions(c: SimulatedController) -> tuple[int, ...]:
    assert c.wait_release(1.0)
    data = c.read_ram(POSITIONS, 12)
    c.write_latch(LATCH_B, c.read_latch(LATCH_B) & 0x03)
    return struct.unpack("<6H", data)


def test_the_host_may_not_touch_the_ram_while_the_controller_holds_it() -> None:
    c = sim()
    c.read_latch(LATCH_B)                      # t = 0: the first tick's cycle holds the RAM
    assert not c.read_latch(LATCH_B) & SHARED_FLAG
    with pytest.raises(AccessViolation):
        c.read_ram(0, 1)
    with pytest.raises(AccessViolation):
        c.write_ram(REFS, b"\x00\x00")
    assert c.violations == 2
    assert c.wait_release(1.0)
    assert c.clock.now() == pytest.approx(CYCLE_S)
    assert c.read_latch(LATCH_B) & SHARED_FLAG
    c.read_ram(0, 128)                         # now allowed
    c.write_latch(LATCH_B, 0)                  # handed back: no more access until the next tick
    with pytest.raises(AccessViolation):
        c.read_ram(0, 1)
    assert c.wait_release(1.0)
    assert c.clock.now() == pytest.approx(TICK_S + CYCLE_S)
    assert c.violations == 3


def test_a_host_that_follows_the_protocol_never_violates_it() -> None:
    c = sim()
    c.write_latch(LATCH_B, 0x01) if c.wait_release(1.0) else None
    for k in range(200):
        host_write_refs(c, [500 + (k % 7)] * 6)
        host_read_positions(c)
    assert c.violations == 0 and c.ticks >= 200


def test_the_pid_reaches_references_within_tolerance_at_the_speed_limits() -> None:
    c = sim(start_units=(500, 500, 500, 500, 500, 500))
    assert c.wait_release(1.0)
    c.write_latch(LATCH_B, 0x01)               # motors on
    target = (700, 300, 650, 100, 900, 520)
    host_write_refs(c, target)
    t0 = c.clock.now()
    c.run_for(0.5)
    moved = np.abs(c.true_positions - 500)
    # no faster than 45°/s (major, 0.27°/unit) and 90°/s (minor, 0.18°/unit)
    limits = np.array([45 / (270 / 999)] * 3 + [90 / (180 / 999)] * 3) * (c.clock.now() - t0)
    assert (moved <= limits + 1e-6).all()
    c.run_for(6.0)
    seen = np.array(host_read_positions(c))
    assert np.abs(seen - target).max() <= 1          # the controller's own reading
    # the true position differs by at most the potentiometer's ±0.25 % (2.5 units)
    assert np.abs(c.true_positions - target).max() <= 2.5 + 1.5


def test_motors_off_means_no_motion_and_zero_power() -> None:
    c = sim()
    host_write_refs(c, (900, 900, 900, 900, 900, 900))
    c.run_for(1.0)
    np.testing.assert_allclose(c.true_positions, c.arm.park_units)
    assert c.wait_release(1.0)
    assert struct.unpack("<6b", c.read_ram(POWERS, 6)) == (0,) * 6


def test_latches_carry_inputs_keys_outputs_and_gripper() -> None:
    c = sim()
    c.inputs, c.key = 0b1010, 7
    a = c.read_latch(LATCH_A)
    assert a & 0x0F == 0b1010 and a >> 4 == 7
    c.write_latch(LATCH_A, 0b0101)
    assert c.outputs == 0b0101
    c.write_latch(LATCH_B, 0x02)
    assert c.gripper_closed and c.read_latch(LATCH_B) & 0x02
    with pytest.raises(ValueError):
        c.read_latch(0x82)
    with pytest.raises(ValueError):
        c.write_latch(LATCH_A, 256)


def test_the_virtual_clock_is_deterministic() -> None:
    runs = []
    for _ in range(2):
        c = sim()
        assert c.wait_release(1.0)
        c.write_latch(LATCH_B, 0x01)
        host_write_refs(c, (600, 420, 300, 700, 100, 800))
        c.run_for(0.7)
        runs.append(c.true_positions.tolist())
    assert runs[0] == runs[1]
