"""Quasi-static holding torque (the package analysis/statics) on the robot, on poses that can be checked by hand.

Hand-built cases of each of its modules: ``tests/test_statics_parts.py``."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest
from conftest import stage_error_line
from scipy.optimize import root

from legged_design.analysis.statics import (
    StaticsError,
    StaticsModel,
    check_masses,
    impossible_from,
    nominal_pose,
    optimise_stance,
    read_design_file,
    statics_sweep,
    support_lp,
)
from legged_design.config.schema import StaticsConfig
from legged_design.design.params import DesignSpace
from legged_design.errors import InputError
from legged_design.paths import RunPaths
from legged_design.robots.description import load_robot
from legged_design.stages.statics import resolve_design_file

G = 9.81
MU = 1.0  # friction coefficient of the LP in these tests
BOLT = DesignSpace.of(load_robot("bolt"))




def _joint(robot, name: str) -> int:
    return robot.joint_index(name)


def _stance_leg_axis(sm: StaticsModel, q: np.ndarray) -> np.ndarray:
    """World x and y of the left lower leg's long axis in the balanced single-support pose (0, 0: vertical)."""
    sm.pose(q, "single")
    knee = mujoco.mj_name2id(sm.model, mujoco.mjtObj.mjOBJ_BODY, "FL_LOWER_LEG")
    return sm.data.xmat[knee].reshape(3, 3)[:2, 2].copy()


def test_a_straight_vertical_leg_needs_no_knee_torque_in_single_support(robot, sm):
    sm.set_added_mass(1.0)
    q = robot.default_joint_pos.copy()
    haa, hfe, kfe = _joint(robot, "FL_HAA"), _joint(robot, "FL_HFE"), _joint(robot, "FL_KFE")
    q[kfe] = 0.0  # straight stance leg; the base tilt that balances the robot depends on the hip angles

    def lean(h: np.ndarray) -> np.ndarray:
        q[[haa, hfe]] = h
        return _stance_leg_axis(sm, q)

    sol = root(lean, np.zeros(2), tol=1e-13)  # the hip angles that make the leg vertical in the world
    assert sol.success and np.abs(lean(sol.x)).max() < 1e-10
    res = support_lp(sm.pose(q, "single"), MU)
    assert res.feasible
    assert abs(res.motor_torque[kfe]) < 1e-3  # the reaction passes through the knee axis
    assert abs(res.motor_torque[hfe]) < 1e-3  # ... and through the hip pitch axis: the foot is under the hip
    # the same stance with the knee bent carries the weight on the knee motor
    q[kfe], q[hfe] = -1.0, 0.5
    bent = support_lp(sm.pose(q, "single"), MU)
    assert abs(bent.motor_torque[kfe]) > 0.5


def test_double_support_feet_share_the_weight_and_the_base_rows_balance(robot, sm):
    sm.set_added_mass(2.0)
    ps = nominal_pose(sm, "double")
    np.testing.assert_allclose(ps.q, robot.mirror_joints(ps.q))  # a mirror-symmetric pose
    res = support_lp(ps, friction=MU)
    assert res.feasible
    f = res.forces
    weight = (sm.robot_mass + 2.0) * G
    assert ps.total_mass == pytest.approx(sm.robot_mass + 2.0)
    assert f[:, 2].sum() == pytest.approx(weight, rel=1e-9)
    np.testing.assert_allclose(f.sum(axis=0)[:2], 0.0, atol=1e-8)
    # lever rule: the CoM's place between the feet splits the weight; the model is mirror-symmetric up to 1 mm
    share = (ps.com[1] - ps.feet[1, 1]) / (ps.feet[0, 1] - ps.feet[1, 1])
    assert f[0, 2] / weight == pytest.approx(share, abs=1e-9)
    assert abs(f[0, 2] - f[1, 2]) < 0.01 * weight
    # the 6 base rows of the equations of motion balance with these forces
    np.testing.assert_allclose(ps.jac_base.T @ f.reshape(-1), ps.bias_base, atol=1e-8 * weight)
    # joint rows: the joint torque is g_joint - J_joint^T f; without a spring the motor gives all of it
    np.testing.assert_allclose(res.joint_torque, ps.bias_joint - ps.jac_joint.T @ f.reshape(-1), atol=1e-12)
    np.testing.assert_allclose(res.motor_torque, res.joint_torque, atol=1e-12)
    # friction: the squeeze force stays in the pyramid
    assert np.all(np.abs(f[:, :2]) <= f[:, 2:3] + 1e-9)


def test_a_pose_whose_com_is_off_the_foot_cannot_be_held(sm):
    sm.set_added_mass(0.0)
    ps = nominal_pose(sm, "single")
    ps.bias_base = ps.bias_base + np.array([0.0, 0.0, 0.0, 0.5, 0.0, 0.0])  # a moment no foot force can give
    assert not support_lp(ps, MU).feasible


def test_the_holding_torque_grows_with_added_mass(sm):
    for stance in ("double", "single"):
        peaks = []
        for m in (0.0, 1.0, 2.0):
            sm.set_added_mass(m)
            peaks.append(support_lp(nominal_pose(sm, stance), MU).peak)
        assert peaks[0] < peaks[1] < peaks[2], (stance, peaks)
    # minimised over crouched poses too
    crouched = StaticsModel(sm.robot, StaticsConfig(random_starts=0, knee_flexion_min=0.8))
    best = []
    for m in (0.0, 2.0):
        crouched.set_added_mass(m)
        opt = optimise_stance(crouched, "double")
        assert opt.result.feasible and np.all(opt.pose.admissible >= -1e-6)
        assert opt.result.peak <= support_lp(nominal_pose(crouched, "double"), MU).peak + 1e-9
        best.append(opt.result.peak)
    assert best[1] > best[0] + 0.1


def test_a_spring_at_rest_in_the_stance_changes_nothing_and_an_offset_shifts_the_knee_by_k_times_it(robot, sm):
    sm.set_added_mass(1.0)
    ps = nominal_pose(sm, "single")  # single support: the foot force is the weight, unique
    plain = support_lp(ps, MU)
    q = ps.q
    hr, hp, kn = q[_joint(robot, "FL_HAA")], q[_joint(robot, "FL_HFE")], q[_joint(robot, "FL_KFE")]
    at_rest = support_lp(ps, MU, spring=BOLT.theta_to_joint(np.array([2.0, 2.0, 2.0, hr, hp, kn])))
    np.testing.assert_allclose(at_rest.motor_torque, plain.motor_torque, atol=1e-9)
    assert at_rest.peak == pytest.approx(plain.peak, abs=1e-9)
    for K, delta in ((1.5, 0.3), (0.7, -0.4)):
        res = support_lp(ps, MU, spring=BOLT.theta_to_joint(np.array([0.0, 0.0, K, hr, hp, kn - delta])))
        shift = res.motor_torque - plain.motor_torque
        knees = [_joint(robot, "FL_KFE"), _joint(robot, "FR_KFE")]
        np.testing.assert_allclose(shift[knees], K * delta, atol=1e-9)  # τ_motor = τ + K (q - q0)
        np.testing.assert_allclose(np.delete(shift, knees), 0.0, atol=1e-9)
        np.testing.assert_allclose(res.spring_torque[knees], -K * delta, atol=1e-12)
    # in double support the LP may redistribute the squeeze force, but a spring at rest still changes nothing
    psd = nominal_pose(sm, "double")
    qd = psd.q
    spring = BOLT.theta_to_joint(np.array([2.0, 2.0, 2.0, qd[0], qd[1], qd[2]]))
    assert support_lp(psd, MU, spring=spring).peak == pytest.approx(support_lp(psd, MU).peak, abs=1e-9)


def test_the_lp_finds_the_best_squeeze_force_in_double_support(robot, sm):
    sm.set_added_mass(1.5)
    ps = nominal_pose(sm, "double")
    q = ps.q
    spring = BOLT.theta_to_joint(np.array([1.0, 0.5, 2.0, q[0] + 0.4, q[1] - 0.3, q[2] + 0.5]))
    K, q0 = spring
    res = support_lp(ps, 0.8, spring=spring)
    assert res.feasible
    # every admissible distribution is the LP's plus a squeeze force along the line between the feet
    f0 = res.forces.reshape(-1)
    scan = []
    for s in np.linspace(-40.0, 40.0, 8001):
        f = (f0 + s * ps.squeeze).reshape(-1, 3)
        if np.all(np.abs(f[:, :2]) <= 0.8 * f[:, 2:3] + 1e-12):
            motor = ps.bias_joint - ps.jac_joint.T @ f.reshape(-1) + K * (q - q0)
            scan.append(np.max(np.abs(motor)))
    assert len(scan) > 100
    assert min(scan) >= res.peak - 1e-9
    assert min(scan) == pytest.approx(res.peak, abs=2e-3)
    np.testing.assert_allclose(res.motor_torque, res.joint_torque + K * (q - q0), atol=1e-12)


def test_the_design_box_lp_never_does_worse_than_no_spring(sm):

    sm.set_added_mass(3.5)
    ps = nominal_pose(sm, "double")
    plain, boxed = support_lp(ps, MU), support_lp(ps, MU, box=BOLT.default_bounds())
    assert boxed.peak < plain.peak - 1.0  # a 2 N·m/rad spring can carry the crouched stance
    assert BOLT.default_bounds().contains(boxed.theta)
    # the design it reports gives the torques it reports
    again = support_lp(ps, MU, spring=BOLT.theta_to_joint(boxed.theta))
    assert again.peak <= boxed.peak + 1e-6


def test_impossible_from_is_the_first_mass_above_the_limit():
    assert impossible_from([0.0, 1.0, 2.0], [1.0, 3.5, 2.0], 2.5) == 1.0
    assert impossible_from([2.0, 0.0, 1.0], [3.5, 1.0, math.inf], 2.5) == 1.0
    assert impossible_from([0.0, 1.0], [1.0, 2.0], 2.5) is None


@pytest.fixture(scope="module")
def sweep(robot):
    return statics_sweep(robot, [0.0, 1.0, 2.0], None, StaticsConfig(random_starts=0, knee_flexion_min=0.8))


def test_the_no_spring_impossible_from_mass_is_monotone_in_the_motor_limit(sweep):
    json.dumps(sweep)  # JSON-ready
    masses = sweep["masses"]
    for stance in ("double", "single"):
        peaks = [r[stance]["no_spring"]["min_peak_torque"] for r in sweep["rows"]]
        assert peaks == sorted(peaks), peaks
        limits = np.linspace(0.0, 1.2 * max(peaks), 40)
        found = [impossible_from(masses, peaks, lim) for lim in limits]
        as_num = [math.inf if x is None else x for x in found]
        assert as_num == sorted(as_num)
        assert found[0] == 0.0 and found[-1] is None and any(x not in (0.0, None) for x in found)
        limit = sweep["torque_limit"]
        assert sweep["no_spring_impossible_from_kg"][stance] == impossible_from(masses, peaks, limit)
    assert sweep["design_impossible_from_kg"] is None
    row = sweep["rows"][-1]["single"]["no_spring"]
    assert set(row["motor_torque"]) == set(sweep["rows"][0]["double"]["no_spring"]["pose"]["joint_pos"])
    assert row["min_peak_torque"] <= row["nominal_peak_torque"] + 1e-9
    assert row["nominal_admissible"] is True


def test_bad_input_is_one_line_naming_it(tmp_path, robot):
    with pytest.raises(InputError, match=r"statics\.masses"):
        check_masses([0.0, -1.0])
    with pytest.raises(StaticsError, match="must be a finite number >= 0"):
        statics_sweep(robot, [-0.5], None, StaticsConfig())
    missing = tmp_path / "nope.json"
    with pytest.raises(InputError, match="nope.json.*not found") as err:
        read_design_file(missing, BOLT)
    assert "\n" not in str(err.value) and "statics.design_file" in str(err.value)
    assert "retrain.design_mass" in str(err.value)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="bad.json.*malformed.*not valid JSON"):
        read_design_file(bad, BOLT)
    bad.write_text(json.dumps({"hip_roll": {"stiffness": 1.0, "rest_angle": 0.0}}))
    with pytest.raises(InputError, match="bad.json.*lacks group 'hip_pitch'"):
        read_design_file(bad, BOLT)
    with pytest.raises(StaticsError, match="stance 'triple' is unknown"):
        StaticsModel(robot, StaticsConfig()).pose(robot.default_joint_pos, "triple")


def test_the_design_file_defaults_to_the_runs_design_at_the_design_mass(tmp_path):
    paths = RunPaths(tmp_path / "run")
    mass = 3.0
    assert resolve_design_file("", paths, mass) is None
    paths.theta(mass).parent.mkdir(parents=True)
    paths.theta(mass).write_text("{}")
    assert resolve_design_file("", paths, mass) == paths.theta(mass)
    assert resolve_design_file("", paths, mass + 1.0) is None  # another mass: another design, absent
    assert resolve_design_file("/x/theta.json", paths, mass).as_posix() == "/x/theta.json"


@pytest.mark.parametrize(("override", "expected"), [
    ("statics.masses=[0.0,-1.0]", r"(?=.*-1\.0)(?=.*statics\.masses).*>= 0"),  # the config's range check
    ("statics.design_file=/no/such/theta.json", r"/no/such/theta\.json.*statics\.design_file.*not found"),
])
def test_the_stage_refuses_bad_input_in_one_line(monkeypatch, capsys, tmp_path, override, expected):
    import re

    from legged_design.stages.statics import main

    line = stage_error_line(main, monkeypatch, capsys, "preset=tiny", f"run_dir={tmp_path / 'run'}", override)
    assert re.search(expected, line), line
