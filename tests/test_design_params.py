"""Design vector: symmetry mapping, sign conventions, Table I, bounds, design dicts, design config validation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from legged_design.config.design import (
    BOConfig,
    DesignConfig,
    DesignConfigError,
    GroupBoundsConfig,
    ObjectiveConfig,
    SpringBoundsConfig,
    validate_design_config,
)
from legged_design.design.params import (
    PAPER_TABLE_I,
    DesignBounds,
    DesignParamError,
    default_bounds,
    dict_to_theta,
    joint_to_theta,
    paper_table_physical,
    paper_table_theta,
    paper_to_physical,
    physical_to_paper,
    theta_paper_to_physical,
    theta_physical_to_paper,
    theta_to_dict,
    theta_to_joint,
)

THETA = np.array([0.3, 1.2, 0.8, 0.05, 0.45, -0.9])


def test_theta_to_joint_applies_symmetry():
    K, q0 = theta_to_joint(THETA)
    np.testing.assert_allclose(K, [0.3, 1.2, 0.8, 0.3, 1.2, 0.8])
    # right hip roll mirrored (both HAA axes +x), pitch and knee equal on both legs
    np.testing.assert_allclose(q0, [0.05, 0.45, -0.9, -0.05, 0.45, -0.9])


@pytest.mark.parametrize("lib", ["numpy", "torch"])
def test_symmetry_round_trip_batched(lib):
    theta = np.random.default_rng(0).normal(size=(4, 3, 6))
    if lib == "torch":
        theta = torch.as_tensor(theta)
    K, q0 = theta_to_joint(theta)
    assert K.shape == (4, 3, 6) and type(K) is type(theta)
    back = joint_to_theta(K, q0)
    np.testing.assert_allclose(np.asarray(back), np.asarray(theta))


def test_joint_to_theta_rejects_asymmetric_values():
    K, q0 = theta_to_joint(THETA)
    q0_bad = q0.copy()
    q0_bad[3] = q0[0]  # right hip roll not mirrored
    with pytest.raises(DesignParamError, match="hip_roll"):
        joint_to_theta(K, q0_bad)
    K_bad = K.copy()
    K_bad[5] += 0.1
    with pytest.raises(DesignParamError, match="knee"):
        joint_to_theta(K_bad, q0)


def test_paper_physical_round_trip():
    assert paper_to_physical(-1.5) == 1.5 and physical_to_paper(1.5) == -1.5
    tp = theta_physical_to_paper(THETA)
    np.testing.assert_allclose(tp[:3], -THETA[:3])
    np.testing.assert_allclose(tp[3:], THETA[3:])
    np.testing.assert_allclose(theta_paper_to_physical(tp), THETA)


def test_table_one_converts_to_nonnegative_stiffness():
    table = paper_table_physical()
    assert sorted(table) == [1.0, 2.0, 3.0]
    for mass, theta in table.items():
        assert np.all(theta[:3] >= 0.0), mass
        assert default_bounds().contains(theta), mass  # default box holds the paper's optima
    np.testing.assert_allclose(paper_table_theta(3), [0.0527, 0.0587, 1.8602, -1.4561, 0.9092, -1.5700])
    assert PAPER_TABLE_I[1.0]["hip_pitch"] == (-1.7645, 0.4433)
    with pytest.raises(DesignParamError, match="no entry"):
        paper_table_theta(5)


def test_theta_dict_round_trip_and_paper_sign():
    d = theta_to_dict(THETA)
    assert d["hip_roll"] == {"stiffness": 0.3, "rest_angle": 0.05, "k_paper": -0.3}
    np.testing.assert_allclose(dict_to_theta(d), THETA)
    d["cost"] = 1.0  # extra top-level keys ignored
    np.testing.assert_allclose(dict_to_theta(d), THETA)
    only_paper = {g: {"k_paper": v["k_paper"], "rest_angle": v["rest_angle"]} for g, v in theta_to_dict(THETA).items()}
    np.testing.assert_allclose(dict_to_theta(only_paper), THETA)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.pop("knee"), "lacks group 'knee'"),
        (lambda d: d["hip_pitch"].pop("rest_angle"), "hip_pitch.*rest_angle"),
        (lambda d: d["hip_roll"].update(stiffness="stiff"), "hip_roll.stiffness"),
        (lambda d: d["knee"].update(k_paper=0.5), "k_paper.*disagrees"),
        (lambda d: d.update(hip_roll=3.0), "must be a mapping"),
        (lambda d: [d["knee"].pop("stiffness"), d["knee"].pop("k_paper")], "lacks 'stiffness'"),
    ],
)
def test_dict_to_theta_rejects_malformed_dicts(mutate, match):
    d = theta_to_dict(THETA)
    mutate(d)
    with pytest.raises(DesignParamError, match=match):
        dict_to_theta(d)


def test_bounds_unit_cube_and_checks():
    b = default_bounds()
    u = np.random.default_rng(1).random((10, 6))
    np.testing.assert_allclose(b.to_unit(b.from_unit(u)), u)
    t = torch.as_tensor(b.from_unit(u))
    np.testing.assert_allclose(b.to_unit(t).numpy(), u)
    bad = THETA.copy()
    bad[3] = 2.0
    with pytest.raises(DesignParamError, match=r"q0_hip_roll = 2 outside bounds"):
        b.check(bad)
    edge = b.upper + 1e-12  # optimiser round-off is clipped, not rejected
    np.testing.assert_array_equal(b.check(edge), b.upper)


def test_bounds_reject_bad_boxes():
    with pytest.raises(DesignParamError, match="K_knee.*must be <"):
        DesignBounds(np.array([0, 0, 1.0, -1, -1, -1]), np.array([1, 1, 1.0, 1, 1, 1]))
    with pytest.raises(DesignParamError, match="K_hip_roll is -0.5 < 0"):
        DesignBounds(np.array([-0.5, 0, 0, -1, -1, -1]), np.ones(6))


def test_default_design_config_is_valid():
    validate_design_config(DesignConfig())


def _cfg(**changes) -> DesignConfig:
    cfg = DesignConfig()
    for path, value in changes.items():
        obj = cfg
        parts = path.split("__")
        for p in parts[:-1]:
            obj = getattr(obj, p)
        setattr(obj, parts[-1], value)
    return cfg


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"bounds__knee__K_min": 3.0}, r"^design\.bounds\.knee\.K_min = 3\.0, design\.bounds\.knee\.K_max = 2\.0: "
                                       r"must satisfy design\.bounds\.knee\.K_min < design\.bounds\.knee\.K_max"),
        ({"bounds__hip_roll__q0_min": 2.0}, r"bounds\.hip_roll\.q0_min = 2\.0, .*: must satisfy .*q0_min < "),
        ({"bounds__hip_pitch__K_min": -1.0}, r"bounds\.hip_pitch\.K_min = -1\.0 is out of range: must be a finite "
                                            r"number >= 0"),
        ({"bo__budget": 5}, r"design\.bo\.num_initial = 10, design\.bo\.budget = 5: must satisfy "
                            r"design\.bo\.budget >= design\.bo\.num_initial"),
        ({"objective__energy_model": "heat"}, r"energy_model = 'heat' is out of range: must be one of 'mechanical'"),
        ({"bo__model": "tpe"}, r"bo\.model = 'tpe' is out of range: must be one of 'composite'"),
        ({"objective__robust_quantile": 1.5}, r"robust_quantile = 1\.5 is out of range: must be a finite number in "
                                             r"\(0, 1\]"),
    ],
)
def test_design_config_errors_name_the_field(changes, match):
    with pytest.raises(DesignConfigError, match=match) as err:
        validate_design_config(_cfg(**changes))
    assert "\n" not in str(err.value)


def test_config_dataclasses_have_defaults():
    for cls in (GroupBoundsConfig, SpringBoundsConfig, ObjectiveConfig, BOConfig, DesignConfig):
        cls()  # every field has a default
        assert all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
                   for f in dataclasses.fields(cls))
    b = DesignBounds.from_config(SpringBoundsConfig())
    np.testing.assert_allclose(b.lower[:3], 0.0)
