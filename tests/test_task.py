"""The task definition on hand-built cells, the monotone reading of judgements, and the per-robot means the cells
take from a hand-built evaluation run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from legged_design.analysis.evaluation import PolicyRun, tracking_summary
from legged_design.analysis.task import (
    command_kind,
    falls_pass,
    last_passing,
    task_cell,
    task_passes,
    why_fails,
)
from legged_design.config.evaluation import TaskConfig

#: The thresholds of these tests, written out (the schema's defaults are pinned separately below).
TASK = {"max_fall_rate": 0.05, "walk_speed_tolerance": 0.5, "walk_min_speed": 0.1, "walk_max_lateral_speed": 0.15,
        "walk_max_yaw_rate": 0.3, "turn_min_fraction": 0.5, "stand_max_speed": 0.1, "stand_max_yaw_rate": 0.2}
WALK, TURN, TURN_RIGHT, STAND = (0.3, 0.0, 0.0), (0.0, 0.0, 0.5), (0.0, 0.0, -0.5), (0.0, 0.0, 0.0)


def cell(fall: float = 0.0, vx: float | None = 0.3, vy_abs: float = 0.0, yaw: float = 0.0, yaw_abs: float = 0.0,
         speed: float = 0.3) -> dict:
    return {"fall_rate": fall, "vx_mean": vx, "vy_mean": 0.0, "vy_abs_mean": vy_abs, "yaw_mean": yaw,
            "yaw_abs_mean": yaw_abs, "speed_abs_mean": speed}


def test_the_schema_defaults_of_the_task():
    assert dataclasses.asdict(TaskConfig()) == TASK


def test_a_cell_that_stands_still_under_a_walk_command_fails_it():
    still = cell(vx=0.0, speed=0.0)
    assert not task_passes(still, WALK, TASK)
    assert why_fails(still, WALK, TASK) == "forward speed 0.000 m/s outside 0.3 m/s ± 50 %"
    assert task_passes(still, STAND, TASK)  # it does stand


def test_a_walk_within_the_tolerance_passes_and_one_outside_fails():
    assert task_passes(cell(vx=0.45), WALK, TASK)  # 50 % above 0.3 m/s: on the bound
    assert task_passes(cell(vx=0.15), WALK, TASK)  # 50 % below
    assert not task_passes(cell(vx=0.1), WALK, TASK)
    assert not task_passes(cell(vx=0.46), WALK, TASK)
    # within 50 % of a slow command but below the least speed of a walk
    assert why_fails(cell(vx=0.09), (0.15, 0.0, 0.0), TASK) == "forward speed 0.090 m/s below 0.1 m/s"
    assert task_passes(cell(vx=0.1), (0.15, 0.0, 0.0), TASK)


def test_a_walk_that_drifts_sideways_or_turns_fails():
    assert task_passes(cell(vy_abs=0.15, yaw_abs=0.3), WALK, TASK)  # on both bounds
    assert why_fails(cell(vy_abs=0.2), WALK, TASK) == "lateral speed 0.200 m/s above 0.15 m/s"
    assert why_fails(cell(yaw_abs=0.4), WALK, TASK) == "yaw rate 0.400 rad/s above 0.3 rad/s"


def test_a_turn_of_the_wrong_sign_fails_and_one_of_half_the_rate_passes():
    assert why_fails(cell(vx=0.0, yaw=-0.5), TURN, TASK) == ("yaw rate -0.500 rad/s short of 50 % of 0.5 rad/s "
                                                             "in its direction")
    assert task_passes(cell(vx=0.0, yaw=0.25), TURN, TASK)  # half of 0.5 rad/s: on the bound
    assert not task_passes(cell(vx=0.0, yaw=0.2), TURN, TASK)
    assert task_passes(cell(vx=0.0, yaw=-0.3), TURN_RIGHT, TASK)
    assert not task_passes(cell(vx=0.0, yaw=0.3), TURN_RIGHT, TASK)


def test_standing_asks_for_little_planar_speed_and_yaw():
    assert task_passes(cell(vx=0.02, speed=0.1, yaw_abs=0.2), STAND, TASK)  # on both bounds
    assert why_fails(cell(vx=0.3, speed=0.3), STAND, TASK) == "planar speed 0.300 m/s above 0.1 m/s"
    assert why_fails(cell(vx=0.0, speed=0.0, yaw_abs=0.5), STAND, TASK) == "yaw rate 0.500 rad/s above 0.2 rad/s"


def test_a_cell_above_the_fall_bound_fails_whatever_the_others_do():
    assert why_fails(cell(fall=0.1), WALK, TASK) == "falls 10 % > 5 %"
    assert task_passes(cell(fall=0.05), WALK, TASK) and falls_pass(cell(fall=0.05), TASK)
    assert not falls_pass(cell(fall=0.1), TASK)
    # the falls-only judgement passes a cell that falls little but does not walk; the task does not
    assert falls_pass(cell(vx=0.0), TASK) and not task_passes(cell(vx=0.0), WALK, TASK)


def test_a_cell_without_a_robot_that_stayed_up_does_no_task_even_without_a_bound_on_falls():
    lenient = {**TASK, "max_fall_rate": 1.0}
    fallen = {"fall_rate": 1.0, **{k: None for k in ("vx_mean", "vy_mean", "vy_abs_mean", "yaw_mean",
                                                     "yaw_abs_mean", "speed_abs_mean")}}
    assert falls_pass(fallen, lenient)
    assert why_fails(fallen, STAND, lenient) == "no robot stayed up"


@pytest.mark.parametrize("command", [(-0.3, 0.0, 0.0), (0.3, 0.0, 0.5), (0.0, 0.2, 0.0)])
def test_commands_without_a_task_definition_are_refused(command):
    with pytest.raises(ValueError, match="no task is defined for the command"):
        why_fails(cell(), command, TASK)


def test_the_kinds_of_command():
    assert [command_kind(c) for c in (WALK, TURN, TURN_RIGHT, STAND)] == ["walk", "turn", "turn", "stand"]


def test_the_last_pass_of_the_unbroken_run_from_the_first():
    assert last_passing([True, True, False, True]) == 1  # a pass after a failure does not count
    assert last_passing([True, True, True]) == 2
    assert last_passing([False, True]) is None
    assert last_passing([]) is None


def test_a_cell_takes_the_per_robot_means_of_the_robots_that_stayed_up():
    # three robots, two samples: the third falls; robot 0 moves at (0.3, 0.4) on average, robot 1 at (0, -0.2)
    lin = np.zeros((2, 3, 3))
    lin[:, 0, 0], lin[:, 0, 1] = [0.2, 0.4], [0.6, 0.2]
    lin[:, 1, 0], lin[:, 1, 1] = [0.1, -0.1], [-0.1, -0.3]
    lin[:, 2, :2] = 5.0
    ang = np.zeros((2, 3, 3))
    ang[:, 0, 2], ang[:, 1, 2], ang[:, 2, 2] = [0.5, -0.1], [-0.4, -0.2], 9.0
    alive = np.array([[True, True, True], [True, True, False]])
    run = PolicyRun(dt=0.02, command=np.zeros((3, 3)), added_mass=np.zeros(3), base_lin_vel=lin, base_ang_vel=ang,
                    base_height=np.full((2, 3), 0.3), motor_torque=np.zeros((2, 3, 6)),
                    joint_vel=np.zeros((2, 3, 6)), alive=alive, fell=np.array([False, False, True]))
    c = task_cell(tracking_summary(run, 2.0))
    assert c["fall_rate"] == pytest.approx(1 / 3)
    assert c["vx_mean"] == pytest.approx(0.15)  # (0.3 + 0.0) / 2
    assert c["vy_mean"] == pytest.approx(0.1)  # (0.4 - 0.2) / 2
    assert c["vy_abs_mean"] == pytest.approx(0.3)  # (0.4 + 0.2) / 2
    assert c["yaw_mean"] == pytest.approx(-0.05)  # (0.2 - 0.3) / 2
    assert c["yaw_abs_mean"] == pytest.approx(0.25)  # (0.2 + 0.3) / 2
    assert c["speed_abs_mean"] == pytest.approx(0.35)  # (0.5 + 0.2) / 2
    nobody = dataclasses.replace(run, fell=np.ones(3, dtype=bool))
    assert task_cell(tracking_summary(nobody, 2.0))["vx_mean"] is None  # NaN becomes None
