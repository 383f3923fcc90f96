"""The motor's torque-speed envelope (24 V bus, back-EMF, current limit) and the joint velocity limit."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from legged_design.envs.legged_env import LeggedEnv
from legged_design.robots.description import load_robot

ACT = load_robot("bolt").actuator


def _hand_bounds(qd: float) -> tuple[float, float]:
    k_e = 60.0 / (2 * np.pi * ACT.speed_constant)  # V s/rad, motor side
    gain = ACT.gear_ratio * ACT.torque_constant / (2 * ACT.phase_resistance)  # N m per volt at the joint
    hi = min(ACT.torque_limit, gain * (ACT.bus_voltage - k_e * ACT.gear_ratio * qd))
    lo = max(-ACT.torque_limit, gain * (-ACT.bus_voltage - k_e * ACT.gear_ratio * qd))
    if qd >= ACT.velocity_limit:
        hi = min(hi, 0.0)
    return lo, hi


def test_the_envelope_leaves_the_current_limit_at_low_speed_and_fades_driving_torque_at_high_speed():
    qd = np.array([0.0, 10.0, -10.0, 60.0, 66.0, 69.0, 75.0, -75.0])
    lo, hi = ACT.torque_bounds(qd)
    np.testing.assert_allclose(lo[:3], -ACT.torque_limit)
    np.testing.assert_allclose(hi[:3], ACT.torque_limit)
    for i, v in enumerate(qd):
        if v >= 0:
            assert (lo[i], hi[i]) == pytest.approx(_hand_bounds(v))
    assert ACT.torque_limit > hi[4] > hi[5] > 0.0  # driving torque fades with speed...
    assert lo[4] == pytest.approx(-ACT.torque_limit)  # ...braking keeps the current limit
    assert hi[6] <= 0.0 and lo[7] >= 0.0  # beyond the velocity limit the drive stops pushing along the motion
    # the envelope is odd: reversing the speed mirrors the bounds
    lo_r, hi_r = ACT.torque_bounds(-qd)
    np.testing.assert_allclose(lo_r, -hi)
    np.testing.assert_allclose(hi_r, -lo)


@pytest.mark.parametrize("envelope", [True, False])
def test_the_simulated_motor_follows_the_envelope_on_a_spinning_joint(make_cfg, envelope):
    # one substep per policy step: the motor torque of the step is bounded at the speed it started with
    cfg = make_cfg("control=T", f"control.motor_envelope={str(envelope).lower()}", "env.num_envs=2",
                   "env.decimation=1", "env.domain_rand.push_robots=false")
    env = LeggedEnv(cfg)
    env.reset_all()
    knee = env.qvel_adr.numpy()[2]
    speed = 66.0
    env.sim.qvel[:, knee] = speed
    env.sim.forward()
    action = torch.zeros(2, 6)
    action[:, 2] = 100.0  # far beyond the limit: the motor gives what it can
    env.step(action)
    force = env.sim.actuator_force[:, 2]
    if envelope:
        bound = _hand_bounds(speed)[1]
        assert bound < ACT.torque_limit
        np.testing.assert_allclose(force, bound, rtol=1e-9)
        assert np.all(env.envelope_binding_fraction() == pytest.approx(1 / 6))  # the knee, one of six joints
    else:
        np.testing.assert_allclose(force, ACT.torque_limit)
        assert env.envelope_binding_fraction() is None
