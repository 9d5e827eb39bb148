"""The host library over the simulated controller, on a virtual clock."""

from __future__ import annotations

import numpy as np
import pytest

from ma2k_bus.errors import SequenceError
from ma2k_bus.robotd.controller import SimulatedController, VirtualClock
from ma2k_bus.robotd.host import ControllerError, Robot
from ma2k_bus.sequence import Sequence, Step, continuous_path_step, park_step

PARK = (500, 500, 167, 500, 500, 500)


def rig(start=PARK) -> tuple[SimulatedController, Robot]:
    clock = VirtualClock()
    sim = SimulatedController(clock=clock, start_units=start)
    robot = Robot(sim, clock, park=PARK)
    robot.init()
    return sim, robot


def test_io_layer_round_trips_and_keeps_the_protocol() -> None:
    sim, robot = rig()
    io = robot.io
    io.put_references((510, 490, 170, 500, 500, 500))
    assert io.references() == (510, 490, 170, 500, 500, 500)
    assert io.increment_references((5, -5, 0, 0, 0, 995)) == (515, 485, 170, 500, 500, 999)
    io.gripper(True)
    io.outputs(0b0110)
    ev = io.events()
    assert ev.gripper_closed and ev.motors_on and sim.outputs == 0b0110
    sim.inputs = 0b0001
    assert io.events().inputs == (True, False, False, False)
    assert len(io.position_errors()) == 6 and len(io.motor_powers()) == 6
    assert sim.violations == 0
    with pytest.raises(ValueError):
        io.put_references((1000, 0, 0, 0, 0, 0))
    with pytest.raises(ValueError):
        io.outputs(16)


def test_init_does_not_move_the_arm() -> None:
    sim, robot = rig(start=(300, 600, 200, 400, 700, 100))
    before = sim.true_positions.copy()
    robot.clock.sleep_until(robot.clock.now() + 1.0)
    robot.io.positions()
    assert np.abs(sim.true_positions - before).max() < 4  # only the potentiometer offset


def test_point_to_point_at_its_rate_arrives_all_joints_together() -> None:
    sim, robot = rig()
    target = (700, 400, 300, 800, 200, 600)
    t0 = robot.clock.now()
    robot.step_ptp(target, rate=9)
    fast = robot.clock.now() - t0
    assert np.abs(np.array(robot.io.positions()) - target).max() <= 3
    # the slowest joint: 200 units of a major axis at 166 units/s, or 300 of a minor at 499
    assert fast >= max(200 / 166, 300 / 499) - 0.05
    t0 = robot.clock.now()
    robot.park()
    assert robot.clock.now() - t0 > fast  # rate 7 is slower than rate 9
    with pytest.raises(ValueError):
        robot.step_ptp(target, rate=0)


def test_continuous_path_tracks_the_micro_steps() -> None:
    sim, robot = rig()
    steps = np.array([[500 + 5 * k, 500 - 3 * k, 167 + 2 * k, 500, 500 + k, 500] for k in range(40)])
    worst = 0.0
    orig = sim._tick

    def watch(t):  # tracking error seen by the controller at every tick
        nonlocal worst
        orig(t)
        refs = np.frombuffer(bytes(sim.ram[0:12]), dtype="<u2")
        worst = max(worst, float(np.abs(refs - sim.true_positions).max()))
    sim._tick = watch
    robot.continuous_path(steps)
    assert np.abs(np.array(robot.io.positions()) - steps[-1]).max() <= 3
    assert worst < 15  # a few micro-steps of lag at most
    assert sim.violations == 0


def test_an_unreachable_target_times_out_with_a_clear_error() -> None:
    sim, robot = rig()
    robot.settle_timeout_s = 0.5
    robot.io.motors(False)
    with pytest.raises(ControllerError, match="did not reach"):
        robot.step_ptp((900, 500, 167, 500, 500, 500), rate=9)


def _program(*steps: Step) -> Sequence:
    return Sequence(steps=(park_step(PARK),) + steps)


def test_sequence_jumps_into_a_subsequence_and_returns() -> None:
    sim, robot = rig()
    a = Step(joints=(520, 500, 167, 500, 500, 500), jump=3, rate=9)      # 1: enter sub at 3
    b = Step(joints=(500, 500, 167, 500, 500, 500), rate=9, output=2)    # 2: after return
    c = Step(joints=(540, 500, 167, 500, 500, 500), rate=9, jump=-1)     # 3: sub, return
    done = robot.run_sequence(_program(a, b, c), max_steps=10)
    assert done == [0, 1, 3, 2, 3]
    assert sim.outputs == 0b0010


def test_sequence_refuses_nesting_and_passes_a_stray_return() -> None:
    _, robot = rig()
    nested = _program(Step(joints=PARK, jump=2, rate=9), Step(joints=PARK, jump=1, rate=9))
    with pytest.raises(SequenceError, match="nest"):
        robot.run_sequence(nested)
    stray = _program(Step(joints=PARK, jump=-1, rate=9), Step(joints=PARK, rate=9))
    assert robot.run_sequence(stray) == [0, 1, 2]


def test_decision_step_follows_the_input_and_loops_are_bounded() -> None:
    sim, robot = rig()
    decide = Step(joints=PARK, mode=1, input=1, jump=3)
    skipped = Step(joints=(600, 500, 167, 500, 500, 500), rate=9)
    target = Step(joints=(520, 500, 167, 500, 500, 500), rate=9)
    sim.inputs = 0b0001
    assert robot.run_sequence(_program(decide, skipped, target)) == [0, 1, 3]
    sim.inputs = 0
    assert robot.run_sequence(_program(decide, skipped, target)) == [0, 1, 2, 3]
    loop = _program(Step(joints=PARK, mode=1, input=1, jump=1))
    sim.inputs = 0b0001
    with pytest.raises(SequenceError, match="loops"):
        robot.run_sequence(loop, max_steps=50)


def test_wait_relative_moves_and_continuous_path_steps() -> None:
    sim, robot = rig()
    rel = Step(joints=(510, 490, 500, 500, 500, 500), mode=3, rate=9, wait=2)   # +10, -10
    t0 = robot.clock.now()
    robot.run_sequence(_program(rel))
    assert robot.clock.now() - t0 >= 2.0
    assert robot.io.references()[:2] == (510, 490)
    cp = continuous_path_step([(510 + k, 490, 167, 500, 500, 500) for k in range(10)])
    robot.run_sequence(_program(cp))
    assert robot.io.references()[0] == 519
    with pytest.raises(SequenceError, match="MODE 5"):
        robot.run_sequence(_program(Step(joints=PARK, mode=5)))


def test_keypad_jog_moves_records_and_stops() -> None:
    sim, robot = rig()
    script = [(0.0, 1), (0.2, 0), (0.25, 14), (0.3, 8), (0.4, 13), (0.45, 14), (0.5, 15)]
    orig = sim.read_latch

    def keys_over_time(address: int) -> int:  # the teach keypad held as the script says
        t = robot.clock.now()
        sim.key = [k for at, k in script if at <= t][-1]
        return orig(address)
    sim.read_latch = keys_over_time  # type: ignore[method-assign]
    steps = robot.keypad_jog(increment=2, timeout_s=5)
    assert len(steps) == 2
    first, second = steps
    assert first.joints[0] > 500          # key 1 held: waist up
    assert second.joints[1] < 500         # key 8 held: shoulder down
    assert second.gripper == 1            # key 13 closed the gripper
    assert robot.clock.now() < 1.0        # key 15 stopped it


def test_lead_by_the_nose_records_micro_steps_no_larger_than_the_speed() -> None:
    sim, robot = rig()
    orig = sim._tick

    def hand(t: float) -> None:  # someone pushes the waist at 100 units/s for 1 s
        if 0.1 < t < 1.1:
            sim.joints[0].position += 100 * 0.02
        orig(t)
    sim._tick = hand  # type: ignore[method-assign]
    step = robot.teach(speed=7, duration_s=1.5)
    ms = np.array(step.micro_steps)
    assert len(ms) > 10
    assert np.abs(np.diff(ms, axis=0)).max() <= 7
    assert ms[-1][0] - ms[0][0] >= 90
    assert sim.motors_on  # motors back on afterwards


def test_a_move_with_an_input_waits_for_it() -> None:
    sim, robot = rig()
    orig = sim._tick

    def input_at_one_second(t: float) -> None:
        if t >= 1.0:
            sim.inputs = 0b0100
        orig(t)
    sim._tick = input_at_one_second  # type: ignore[method-assign]
    t0 = robot.clock.now()
    robot.run_sequence(_program(Step(joints=(520, 500, 167, 500, 500, 500), rate=9, input=3)))
    assert robot.clock.now() - t0 >= 1.0
    assert abs(robot.io.positions()[0] - 520) <= 3
    robot.settle_timeout_s = 0.5
    sim._tick = orig  # type: ignore[method-assign]
    sim.inputs = 0
    with pytest.raises(ControllerError, match="input 2 never came on"):
        robot.run_sequence(_program(Step(joints=PARK, rate=9, input=2)))
