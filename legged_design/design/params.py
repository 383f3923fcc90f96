r"""Design vector of the parallel elastic actuators (PEAs) and its mapping to the 6 joints.

Every joint j carries a linear torsion spring in parallel with its motor,

.. math::

    \tau_{spring,j} = -K_j (q_j - q_{0,j}), \qquad K_j \ge 0,

the *physical* convention of the project. The paper writes :math:`\tau = k (q - q_0)` and reports negative
:math:`k` (Table I), so :math:`k_{paper} = -K`; rest angles have the same meaning in both conventions.

Left/right symmetry (paper Eq. 8-10) leaves 6 free parameters,

.. math::

    \theta = (K_{hr}, K_{hp}, K_{kn}, q_{0,hr}, q_{0,hp}, q_{0,kn}),

where :math:`q_{0,hr}` is the LEFT hip roll rest angle. Joints are ordered as in the robot description,
``FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE`` (FL = left leg, FR = right leg). Both HAA axes are +x, so a
mirror-symmetric pose has :math:`q_{FR\_HAA} = -q_{FL\_HAA}`; hence

* hip roll:  :math:`K_{FL\_HAA} = K_{FR\_HAA} = K_{hr}`,  :math:`q_{0,FL\_HAA} = q_{0,hr}`,
  :math:`q_{0,FR\_HAA} = -q_{0,hr}`;
* hip pitch and knee: stiffness and rest angle equal on both legs.

Functions accept NumPy arrays or torch tensors of shape ``(..., 6)`` and return the same kind.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import torch

from legged_design.errors import InputError
from legged_design.robots.description import DEFAULT_ROBOT, robot_spec

#: The robot whose joints the design vector maps to; its ``robot.yaml`` holds the joint order, the spring groups
#: and the mirror map, the one source of these facts.
DESIGN_ROBOT = DEFAULT_ROBOT
_ROBOT = robot_spec(DESIGN_ROBOT)

JOINT_NAMES: tuple[str, ...] = _ROBOT.joint_names
GROUP_NAMES: tuple[str, ...] = _ROBOT.spring_group_names
PARAM_NAMES: tuple[str, ...] = tuple(f"K_{g}" for g in GROUP_NAMES) + tuple(f"q0_{g}" for g in GROUP_NAMES)


def _group_maps() -> tuple[tuple[int, ...], tuple[float, ...]]:
    group = [-1] * len(JOINT_NAMES)
    sign = [1.0] * len(JOINT_NAMES)
    for g, grp in enumerate(_ROBOT.spring_groups):
        left, right = JOINT_NAMES.index(grp.left), JOINT_NAMES.index(grp.right)
        group[left] = group[right] = g
        sign[right] = float(_ROBOT.mirror_sign[right])
    if -1 in group:
        raise DesignParamError(f"joint {JOINT_NAMES[group.index(-1)]} belongs to no spring group of "
                               f"{DESIGN_ROBOT}'s robot.yaml")
    return tuple(group), tuple(sign)


class DesignParamError(InputError, ValueError):
    """A design vector, bound or design dictionary is malformed (one-line message)."""


#: Group index of each joint.
JOINT_GROUP: tuple[int, ...]
#: Sign relating each joint's rest angle to its group's q0 (the right joint of a group is the mirror image).
Q0_SIGN: tuple[float, ...]
JOINT_GROUP, Q0_SIGN = _group_maps()
NUM_PARAMS = len(PARAM_NAMES)
NUM_JOINTS = len(JOINT_NAMES)

ArrayT = TypeVar("ArrayT", np.ndarray, torch.Tensor)

#: Table I of the paper: added base mass [kg] -> group -> (k*, q0*) in the PAPER convention (k = -K).
PAPER_TABLE_I: dict[float, dict[str, tuple[float, float]]] = {
    1.0: {"hip_roll": (-0.3729, 0.1313), "hip_pitch": (-1.7645, 0.4433), "knee": (-1.7502, -0.3176)},
    2.0: {"hip_roll": (-0.0253, 0.0384), "hip_pitch": (-0.1025, -0.3300), "knee": (-1.2504, -1.5699)},
    3.0: {"hip_roll": (-0.0527, -1.4561), "hip_pitch": (-0.0587, 0.9092), "knee": (-1.8602, -1.5700)},
}


def _like(ref: ArrayT, values: Sequence[float]) -> ArrayT:
    if isinstance(ref, torch.Tensor):
        return torch.as_tensor(values, dtype=ref.dtype, device=ref.device)
    return np.asarray(values, dtype=np.result_type(ref.dtype, np.float64))


def _check_last_dim(x: np.ndarray | torch.Tensor, n: int, what: str) -> None:
    if x.ndim < 1 or x.shape[-1] != n:
        raise DesignParamError(f"{what} must have shape (..., {n}), got {tuple(x.shape)}")


def theta_to_joint(theta: ArrayT) -> tuple[ArrayT, ArrayT]:
    r"""Expand designs ``(..., 6)`` to per-joint stiffness and rest angle ``(..., 6)`` each.

    :math:`K_j = \theta_{g(j)}`, :math:`q_{0,j} = s_j \theta_{3 + g(j)}` with group map :data:`JOINT_GROUP` and
    mirror signs :data:`Q0_SIGN`.
    """
    _check_last_dim(theta, NUM_PARAMS, "theta")
    idx = list(JOINT_GROUP)
    sign = _like(theta, Q0_SIGN)
    K = theta[..., idx]
    q0 = theta[..., [3 + g for g in idx]] * sign
    return K, q0


def joint_to_theta(K: ArrayT, q0: ArrayT, atol: float = 1e-9) -> ArrayT:
    """Inverse of :func:`theta_to_joint`; raises if the per-joint values break the left/right symmetry."""
    _check_last_dim(K, NUM_JOINTS, "K")
    _check_last_dim(q0, NUM_JOINTS, "q0")
    sign = _like(q0, Q0_SIGN)
    q0s = q0 * sign
    lib = torch if isinstance(K, torch.Tensor) else np
    for g, name in enumerate(GROUP_NAMES):
        if lib.any(abs(K[..., g] - K[..., g + 3]) > atol):
            raise DesignParamError(f"stiffness of {name} differs between legs; symmetry requires equal K")
        if lib.any(abs(q0s[..., g] - q0s[..., g + 3]) > atol):
            right = JOINT_NAMES[g + 3]
            rule = "equal q0" if Q0_SIGN[g + 3] > 0 else f"q0 of {right} = -q0 of {JOINT_NAMES[g]}"
            raise DesignParamError(f"rest angle of {name} breaks the symmetry ({rule})")
    if isinstance(K, torch.Tensor):
        return torch.cat([K[..., :3], q0s[..., :3]], dim=-1)
    return np.concatenate([K[..., :3], q0s[..., :3]], axis=-1)


def paper_to_physical(k_paper: ArrayT | float) -> ArrayT | float:
    """Paper stiffness ``k`` (``tau = k (q - q0)``) to physical ``K = -k``."""
    return -k_paper


def physical_to_paper(K: ArrayT | float) -> ArrayT | float:
    """Physical stiffness ``K`` (``tau = -K (q - q0)``) to the paper's ``k = -K``."""
    return -K


def theta_paper_to_physical(theta_paper: ArrayT) -> ArrayT:
    """``(k_hr, k_hp, k_kn, q0_hr, q0_hp, q0_kn)`` in the paper convention to the physical theta."""
    _check_last_dim(theta_paper, NUM_PARAMS, "theta_paper")
    sign = _like(theta_paper, (-1.0, -1.0, -1.0, 1.0, 1.0, 1.0))
    return theta_paper * sign


def theta_physical_to_paper(theta: ArrayT) -> ArrayT:
    """Physical theta to the paper convention (stiffness negated, rest angles unchanged)."""
    return theta_paper_to_physical(theta)


@dataclass(frozen=True)
class DesignBounds:
    """Box ``lower <= theta <= upper`` in the physical convention, with unit-cube normalisation.

    ``to_unit(theta) = (theta - lower) / (upper - lower)`` and ``from_unit`` its inverse; BO works in the unit
    cube so that all 6 parameters have comparable GP length-scales.
    """

    lower: np.ndarray
    upper: np.ndarray
    names: tuple[str, ...] = PARAM_NAMES

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, dtype=np.float64).reshape(-1)
        hi = np.asarray(self.upper, dtype=np.float64).reshape(-1)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        if lo.shape != (NUM_PARAMS,) or hi.shape != (NUM_PARAMS,):
            raise DesignParamError(f"bounds must have 6 entries, got {lo.shape[0]} and {hi.shape[0]}")
        if len(self.names) != NUM_PARAMS:
            raise DesignParamError(f"bounds need 6 parameter names, got {len(self.names)}")
        for i, name in enumerate(self.names):
            if not (np.isfinite(lo[i]) and np.isfinite(hi[i])):
                raise DesignParamError(f"bound of {name} is not finite")
            if lo[i] >= hi[i]:
                raise DesignParamError(f"lower bound of {name} ({lo[i]}) must be < upper bound ({hi[i]})")
        for g in range(3):
            if lo[g] < 0.0:
                raise DesignParamError(
                    f"lower bound of {self.names[g]} is {lo[g]} < 0; physical stiffness K >= 0 (paper k = -K)"
                )

    @classmethod
    def from_config(cls, cfg: Any) -> DesignBounds:
        """Build from a :class:`legged_design.config.design.SpringBoundsConfig` (or dict/DictConfig)."""

        def get(obj: Any, name: str) -> Any:
            return obj[name] if isinstance(obj, Mapping) else getattr(obj, name)

        groups = [get(cfg, g) for g in GROUP_NAMES]
        lower = [float(get(g, "K_min")) for g in groups] + [float(get(g, "q0_min")) for g in groups]
        upper = [float(get(g, "K_max")) for g in groups] + [float(get(g, "q0_max")) for g in groups]
        return cls(np.array(lower), np.array(upper))

    @property
    def range(self) -> np.ndarray:
        return self.upper - self.lower

    def as_tensor(self, dtype: torch.dtype = torch.float64, device: str | torch.device = "cpu") -> torch.Tensor:
        """``(2, 6)`` tensor ``[lower; upper]`` as BoTorch expects."""
        return torch.as_tensor(np.stack([self.lower, self.upper]), dtype=dtype, device=device)

    def to_unit(self, theta: ArrayT) -> ArrayT:
        _check_last_dim(theta, NUM_PARAMS, "theta")
        return (theta - _like(theta, self.lower)) / _like(theta, self.range)

    def from_unit(self, u: ArrayT) -> ArrayT:
        _check_last_dim(u, NUM_PARAMS, "unit-cube design")
        return _like(u, self.lower) + u * _like(u, self.range)

    def check(self, theta: ArrayT, rtol: float = 1e-9) -> ArrayT:
        """Raise :class:`DesignParamError` naming the first parameter outside the box; clip round-off.

        Values within ``rtol * range`` of a bound (optimisers' round-off) are clipped onto the bound.
        """
        _check_last_dim(theta, NUM_PARAMS, "theta")
        t = theta.detach().cpu().numpy() if isinstance(theta, torch.Tensor) else np.asarray(theta)
        t2 = t.reshape(-1, NUM_PARAMS)
        if not np.all(np.isfinite(t2)):
            row, col = np.argwhere(~np.isfinite(t2))[0]
            raise DesignParamError(f"theta row {row}: {self.names[col]} is not finite ({t2[row, col]})")
        tol = rtol * self.range
        bad = (t2 < self.lower - tol) | (t2 > self.upper + tol)
        if np.any(bad):
            row, col = np.argwhere(bad)[0]
            raise DesignParamError(
                f"theta row {row}: {self.names[col]} = {t2[row, col]:.6g} outside bounds "
                f"[{self.lower[col]:.6g}, {self.upper[col]:.6g}]"
            )
        if isinstance(theta, torch.Tensor):
            lo = _like(theta, self.lower)
            hi = _like(theta, self.upper)
            return torch.maximum(torch.minimum(theta, hi), lo)
        return np.clip(theta, self.lower, self.upper)

    def contains(self, theta: np.ndarray | torch.Tensor) -> bool:
        try:
            self.check(theta)
        except DesignParamError:
            return False
        return True

    def to_dict(self) -> dict[str, list[float]]:
        return {"names": list(self.names), "lower": self.lower.tolist(), "upper": self.upper.tolist()}


def default_bounds() -> DesignBounds:
    """Bounds of the default :class:`~legged_design.config.design.SpringBoundsConfig`."""
    from legged_design.config.design import SpringBoundsConfig

    return DesignBounds.from_config(SpringBoundsConfig())


def theta_to_dict(theta: np.ndarray | torch.Tensor | Sequence[float]) -> dict[str, dict[str, float]]:
    """One design to ``{group: {"stiffness": K, "rest_angle": q0, "k_paper": -K}}``.

    ``rest_angle`` of ``hip_roll`` is the left leg's; the right leg uses its negative.
    """
    t = theta.detach().cpu().numpy() if isinstance(theta, torch.Tensor) else np.asarray(theta, dtype=np.float64)
    t = t.reshape(-1)
    if t.shape != (NUM_PARAMS,):
        raise DesignParamError(f"theta must have 6 entries, got {t.shape[0]}")
    return {
        name: {
            "stiffness": float(t[g]),
            "rest_angle": float(t[3 + g]),
            "k_paper": float(physical_to_paper(float(t[g]))),
        }
        for g, name in enumerate(GROUP_NAMES)
    }


def dict_to_theta(d: Mapping[str, Any]) -> np.ndarray:
    """Inverse of :func:`theta_to_dict` (extra top-level keys such as ``"cost"`` are ignored).

    A group may give ``stiffness`` (physical K) or only ``k_paper``; if both are given they must agree.
    """
    if not isinstance(d, Mapping):
        raise DesignParamError(f"design dict must be a mapping, got {type(d).__name__}")
    theta = np.zeros(NUM_PARAMS)
    for g, name in enumerate(GROUP_NAMES):
        if name not in d:
            raise DesignParamError(f"design dict lacks group {name!r}; needs {', '.join(GROUP_NAMES)}")
        entry = d[name]
        if not isinstance(entry, Mapping):
            raise DesignParamError(f"design dict entry {name!r} must be a mapping with stiffness and rest_angle")
        if "stiffness" in entry:
            K = _num(entry["stiffness"], f"{name}.stiffness")
            if "k_paper" in entry:
                kp = _num(entry["k_paper"], f"{name}.k_paper")
                if not math.isclose(kp, -K, rel_tol=1e-9, abs_tol=1e-12):
                    raise DesignParamError(f"{name}.k_paper = {kp} disagrees with stiffness {K} (k_paper = -K)")
        elif "k_paper" in entry:
            K = -_num(entry["k_paper"], f"{name}.k_paper")
        else:
            raise DesignParamError(f"design dict entry {name!r} lacks 'stiffness' (or 'k_paper')")
        if K < 0.0:
            raise DesignParamError(f"{name}.stiffness = {K} is negative; a design holds the physical K >= 0 "
                                   "(the paper's k is -K)")
        if "rest_angle" not in entry:
            raise DesignParamError(f"design dict entry {name!r} lacks 'rest_angle'")
        theta[g] = K
        theta[3 + g] = _num(entry["rest_angle"], f"{name}.rest_angle")
    return theta


def _num(value: Any, where: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DesignParamError(f"{where} = {value!r} is not a number") from None
    if not math.isfinite(v):
        raise DesignParamError(f"{where} = {value!r} is not finite")
    return v


def paper_table_theta(mass: float) -> np.ndarray:
    """Table I optimum for an added mass as a physical theta (K = -k* >= 0, q0 = q0*)."""
    key = float(mass)
    if key not in PAPER_TABLE_I:
        raise DesignParamError(f"Table I has no entry for added mass {mass} kg; known: {sorted(PAPER_TABLE_I)}")
    row = PAPER_TABLE_I[key]
    k = np.array([row[g][0] for g in GROUP_NAMES])
    q0 = np.array([row[g][1] for g in GROUP_NAMES])
    return np.concatenate([paper_to_physical(k), q0])


def paper_table_physical() -> dict[float, np.ndarray]:
    """All of Table I as ``{mass: physical theta}``."""
    return {m: paper_table_theta(m) for m in PAPER_TABLE_I}
