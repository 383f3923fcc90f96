"""Replay cost J: exactness on synthetic roll-outs, fast path vs reference, energy physics, roll-out file format."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from legged_design.config.design import ENERGY_MODELS, ObjectiveConfig
from legged_design.design.objective import (
    ObjectiveError,
    RolloutObjective,
    cost_upper_bound,
    energy_model_variation,
    motor_torque,
    reference_cost,
    spring_work,
)
from legged_design.design.params import DesignBounds, DesignParamError, default_bounds, theta_to_joint
from legged_design.design.rollout_file import (
    Rollout,
    RolloutFormatError,
    load_rollout,
    read_sidecar,
    save_rollout,
    synthetic_rollout,
    validate_rollout,
)
from legged_design.paths import RunPathError, RunPaths, rollout_filename

THETA_STAR = np.array([0.8, 1.2, 1.0, 0.2, 0.5, -0.8])

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def exact_rollout() -> Rollout:
    return synthetic_rollout(8, 3.0, 100.0, theta_star=THETA_STAR, seed=3)


@pytest.fixture(scope="module")
def noisy_rollout() -> Rollout:
    return synthetic_rollout(12, 3.0, 100.0, theta_star=THETA_STAR, residual=0.3, spike_fraction=0.01,
                             fall_fraction=0.25, seed=4)


def _random_theta(n: int, seed: int = 0, bounds: DesignBounds | None = None) -> np.ndarray:
    b = default_bounds() if bounds is None else bounds
    return b.from_unit(np.random.default_rng(seed).random((n, 6)))


# ------------------------------------------------------------------ synthetic optimum
def test_spring_at_theta_star_cancels_motor_torque(exact_rollout):
    tm = motor_torque(exact_rollout, THETA_STAR)
    assert np.nanmax(np.abs(tm)) < 1e-12
    assert np.nanmax(np.abs(motor_torque(exact_rollout, np.zeros(6)))) > 0.1


@pytest.mark.parametrize("energy_model", ENERGY_MODELS)
def test_cost_is_minimal_at_theta_star(exact_rollout, energy_model):
    obj = RolloutObjective(exact_rollout, default_bounds(), energy_model=energy_model, dtype="float64")
    at_star = obj.breakdown(THETA_STAR)
    assert float(at_star.robust_max[0]) < 1e-12
    others = _random_theta(256)
    rng = np.random.default_rng(1)
    near = np.clip(THETA_STAR + rng.normal(scale=0.01, size=(64, 6)), default_bounds().lower, default_bounds().upper)
    J = obj(np.concatenate([others, near])).numpy()
    assert float(at_star.cost[0]) <= J.min() + 1e-12


def test_cost_invariant_to_robot_order(noisy_rollout):
    theta = _random_theta(32, seed=5)
    perm = np.random.default_rng(0).permutation(noisy_rollout.num_robots)
    for model in ENERGY_MODELS:
        a = RolloutObjective(noisy_rollout, default_bounds(), energy_model=model, dtype="float64")(theta)
        b = RolloutObjective(noisy_rollout.subset(perm), default_bounds(), energy_model=model, dtype="float64")(theta)
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("robust_mode", ["per_joint", "pooled"])
@pytest.mark.parametrize("energy_model", ENERGY_MODELS)
def test_fast_path_matches_reference(noisy_rollout, energy_model, robust_mode):
    cfg = ObjectiveConfig(energy_model=energy_model, robust_mode=robust_mode, dtype="float64", k_intervals=8)
    obj = RolloutObjective(noisy_rollout, default_bounds(), cfg)
    theta = _random_theta(6, seed=2)
    theta[0, :3] = default_bounds().upper[:3]  # interval edges
    theta[1, :3] = 0.0
    b = obj.breakdown(theta)
    for i in range(len(theta)):
        ref = reference_cost(noisy_rollout, theta[i], cfg)
        assert float(b.cost[i]) == pytest.approx(ref["cost"], rel=1e-10, abs=1e-10)
        np.testing.assert_allclose(b.robust_max_joint[i].numpy(), ref["robust_max_joint"], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(b.energy_joint[i].numpy(), ref["energy_joint"], rtol=1e-9, atol=1e-12)


def test_float32_path_close_to_float64(noisy_rollout):
    theta = _random_theta(64, seed=7)
    for model in ("positive", "joule"):
        a = RolloutObjective(noisy_rollout, default_bounds(), energy_model=model, dtype="float32")(theta)
        b = RolloutObjective(noisy_rollout, default_bounds(), energy_model=model, dtype="float64")(theta)
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_robust_max_drops_spikes():
    ro = synthetic_rollout(6, 3.0, 100.0, theta_star=THETA_STAR, spike_fraction=0.003, seed=0)
    b = RolloutObjective(ro, default_bounds(), dtype="float64").breakdown(THETA_STAR)
    assert float(b.robust_max[0]) < 1e-9  # 0.3 % spikes of 3 N m lie above the 0.99 quantile
    ref = reference_cost(ro, THETA_STAR, ObjectiveConfig(robust_quantile=1.0))
    assert ref["robust_max"] == pytest.approx(3.0)


# ------------------------------------------------------------------ energy physics
def test_spring_net_work_equals_minus_delta_potential(noisy_rollout):
    theta = np.array([1.5, 0.7, 1.9, -0.4, 0.9, -1.2])
    K, q0 = theta_to_joint(theta)
    dU = np.zeros(6)
    for r in range(noisy_rollout.num_robots):
        v = noisy_rollout.valid[r]
        last = np.flatnonzero(v)[-1]  # valid samples form a prefix (falls end the record)
        U = 0.5 * K * (noisy_rollout.q[r, [0, last]] - q0) ** 2
        dU += U[1] - U[0]
    np.testing.assert_allclose(spring_work(noisy_rollout, theta), -dU, rtol=1e-10, atol=1e-12)
    # the motor's signed work changes by exactly +dU when the spring is added
    obj = RolloutObjective(noisy_rollout, default_bounds(), energy_model="mechanical", dtype="float64")
    e = obj.breakdown(np.stack([theta, np.zeros(6)])).energy_joint.numpy()
    np.testing.assert_allclose((e[0] - e[1]) * obj.total_time, dU, rtol=1e-9, atol=1e-12)


def test_joule_uses_bolt_constants(exact_rollout):
    obj = RolloutObjective(exact_rollout, default_bounds(), energy_model="joule", dtype="float64")
    assert obj.joule_scale == pytest.approx(0.2324751 / (0.025 * 9.0) ** 2)
    # constant 1 N m on one joint for the whole record -> R (1 / (Kt N))^2 W
    ro = Rollout(q=np.zeros((2, 50, 6)), qd=np.zeros((2, 50, 6)), tau=np.ones((2, 50, 6)), dt=0.01)
    e = RolloutObjective(ro, default_bounds(), energy_model="joule").breakdown(np.zeros(6)).energy_joint
    np.testing.assert_allclose(e.numpy(), obj.joule_scale * np.ones((1, 6)), rtol=1e-12)


@pytest.mark.parametrize("energy_model", ENERGY_MODELS)
def test_cost_upper_bound_holds_for_clipped_torques_and_is_reached_at_the_motor_limits(energy_model):
    """The bound given to a closed-loop candidate with no sample: no roll-out within the motor's torque and
    velocity limits costs more, and one at both limits all the time costs exactly that."""
    cfg, tau_lim, qd_lim, dt = ObjectiveConfig(energy_model=energy_model), 2.7, 69.8, 0.005
    bound = cost_upper_bound(cfg, tau_lim, qd_lim)
    rng = np.random.default_rng(3)
    qd = rng.uniform(-qd_lim, qd_lim, (4, 200, 6))
    q = np.cumsum(qd * dt, axis=1)
    random = Rollout(q=q, qd=qd, tau=rng.uniform(-tau_lim, tau_lim, (4, 200, 6)), dt=dt)
    assert reference_cost(random, np.zeros(6), cfg)["cost"] < bound
    at_limits = Rollout(q=np.cumsum(np.full((2, 200, 6), qd_lim * dt), axis=1), qd=np.full((2, 200, 6), qd_lim),
                        tau=np.full((2, 200, 6), tau_lim), dt=dt)
    assert reference_cost(at_limits, np.zeros(6), cfg)["cost"] == pytest.approx(bound, rel=1e-9)


def test_signed_mechanical_energy_barely_depends_on_theta():
    ro = synthetic_rollout(10, 4.0, 100.0, theta_star=THETA_STAR, residual=0.2, seed=5)
    var = energy_model_variation(ro, default_bounds(), n_points=256)
    assert set(var) == {*ENERGY_MODELS, "robust_max"}
    mech = var["mechanical"]["max"] - var["mechanical"]["min"]
    for model in ("positive", "absolute", "joule"):
        assert var[model]["max"] - var[model]["min"] > 20 * mech, model


# ------------------------------------------------------------------ bad input
def test_unknown_energy_model_lists_valid_names(exact_rollout):
    msg = "unknown energy model 'heat'; valid: mechanical, positive, absolute, joule"
    with pytest.raises(ObjectiveError, match=msg):
        RolloutObjective(exact_rollout, default_bounds(), energy_model="heat")


def test_theta_outside_bounds_names_parameter(exact_rollout):
    obj = RolloutObjective(exact_rollout, default_bounds())
    theta = np.tile(THETA_STAR, (3, 1))
    theta[2, 2] = 2.5
    with pytest.raises(DesignParamError, match=r"theta row 2: K_knee = 2\.5 outside bounds \[0, 2\]") as err:
        obj(theta)
    assert "\n" not in str(err.value)


# ------------------------------------------------------------------ roll-out file format
def test_rollout_filename_helpers(tmp_path):
    assert rollout_filename(3) == "mass_3.npz"
    assert rollout_filename(3.0) == "mass_3.npz"
    assert rollout_filename(1.5) == "mass_1.5.npz"
    assert RunPaths(tmp_path).rollout(2.0) == tmp_path / "rollouts" / "mass_2.npz"
    with pytest.raises(RunPathError, match="added mass"):
        rollout_filename(-1.0)


def test_save_load_round_trip_with_sidecar(tmp_path, noisy_rollout):
    ro = noisy_rollout.subset(np.arange(noisy_rollout.num_robots))  # a copy: the fixture is shared
    ro.extras["contact"] = np.zeros((ro.num_robots, ro.num_samples, 2), dtype=bool)
    ro.extras["motor_torque_limit"] = 2.7
    path = save_rollout(RunPaths(tmp_path).rollout(3.0), ro, meta={"checkpoint": "train/model_2.pt", "seed": 1})
    back = load_rollout(path)
    np.testing.assert_array_equal(back.valid, ro.valid)
    np.testing.assert_array_equal(back.q[ro.valid], ro.q[ro.valid])
    assert back.dt == ro.dt and back.joint_names == ro.joint_names
    assert float(back.extras["motor_torque_limit"]) == 2.7
    assert read_sidecar(path) == {"checkpoint": "train/model_2.pt", "seed": 1} == back.meta
    theta = _random_theta(4)
    torch.testing.assert_close(RolloutObjective(back)(theta), RolloutObjective(ro)(theta))


def _arrays(**changes):
    ro = synthetic_rollout(2, 0.2, 100.0, seed=0)
    a = ro.to_arrays()
    a.update(changes)
    return a


@pytest.mark.parametrize(
    "arrays, match",
    [
        ({k: v for k, v in _arrays().items() if k != "tau"}, "lacks field 'tau'"),
        (_arrays(qd=np.zeros((2, 19, 6))), r"shapes disagree: q \(2, 20, 6\), qd \(2, 19, 6\)"),
        (_arrays(q=np.zeros((2, 20, 5)), qd=np.zeros((2, 20, 5)), tau=np.zeros((2, 20, 5))), "has 5 joints"),
        (_arrays(joint_names=np.array(["FR_HAA", "FR_HFE", "FR_KFE", "FL_HAA", "FL_HFE", "FL_KFE"])),
         "joint_names.*in this order"),
        (_arrays(dt=0.0), r"'dt' = 0\.0 must be"),
        (_arrays(dt=-0.01), r"'dt' = -0\.01 must be"),
        (_arrays(valid=np.ones((2, 19), dtype=bool)), r"'valid' has shape \(2, 19\)"),
    ],
)
def test_bad_rollouts_give_one_line_errors(arrays, match):
    with pytest.raises(RolloutFormatError, match=match) as err:
        validate_rollout(arrays)
    assert "\n" not in str(err.value)


def test_nan_only_allowed_at_invalid_samples(tmp_path):
    a = _arrays()
    a["tau"] = a["tau"].copy()
    a["tau"][1, 5, 2] = np.nan
    with pytest.raises(RolloutFormatError, match=r"'tau' has 1 NaN/inf values at valid samples .*robot 1, sample 5, "
                                                 r"joint FL_KFE"):
        validate_rollout(a)
    a["valid"] = a["valid"].copy()
    a["valid"][1, 5:] = False
    validate_rollout(a)


def test_load_reports_missing_field_with_file_name(tmp_path):
    a = {k: v for k, v in _arrays().items() if k != "tau"}
    path = tmp_path / "mass_3.npz"
    np.savez(path, **a)
    with pytest.raises(RolloutFormatError, match=r"mass_3\.npz: roll-out lacks field 'tau'"):
        load_rollout(path)
    with pytest.raises(RolloutFormatError, match="does not exist"):
        load_rollout(tmp_path / "mass_9.npz")
