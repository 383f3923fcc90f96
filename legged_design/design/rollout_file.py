"""Roll-out files: the interface between the roll-out stage and the design stage.

A roll-out of a trained policy lives in ``runs/<name>/rollouts/mass_<m>.npz``
(:meth:`legged_design.paths.RunPaths.rollout`) with a JSON provenance sidecar ``mass_<m>.json``. The ``.npz`` holds

=========================  ===============  ==========================================================
key                        shape / type     meaning
=========================  ===============  ==========================================================
``q``                      (R, T, 6) float  joint positions [rad] at the START of physics step k
``qd``                     (R, T, 6) float  joint velocities [rad/s] at the start of step k
``tau``                    (R, T, 6) float  joint torque [N m] during step k (piecewise constant): the motor's,
                                            plus the spring's when one was fitted while recording
``dt``                     scalar > 0       seconds between samples
``joint_names``            (6,) str         must equal ``FL_HAA FL_HFE FL_KFE FR_HAA FR_HFE FR_KFE``
``added_mass``             scalar           kg added to the base
``valid``                  (R, T) bool      False after a robot fell (samples excluded); default all True
``fell``                   (R,) bool        robot fell during the roll-out; default ``~valid.all(1)``
``tau_spring``             (R, T, 6)        optional: the share of ``tau`` a fitted spring gave (absent: none)
``contact``                (R, T, 2)        optional foot contacts (left, right)
``base_lin_vel``           (R, T, 3)        optional base linear velocity
``base_ang_vel``           (R, T, 3)        optional base angular velocity
``torque_limit_recorded``  scalar           optional torque limit active while recording
``motor_torque_limit``     scalar           optional motor torque limit (2.7 N m on Bolt)
=========================  ===============  ==========================================================

R robots, T samples. The exact work of ``tau`` over step k is ``tau[k] * (q[k+1] - q[k])``; consumers use
position differences, never ``qd * dt`` (``qd`` at sample instants is biased against the step's mean velocity).
NaN is allowed only at samples marked invalid. :func:`validate_rollout` raises :class:`RolloutFormatError`
with a one-line message naming the field and the fix.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.design.params import JOINT_NAMES, NUM_JOINTS, Q0_SIGN, theta_to_joint
from legged_design.errors import InputError
from legged_design.jsonio import to_builtin

REQUIRED_FIELDS: tuple[str, ...] = ("q", "qd", "tau", "dt", "joint_names", "added_mass")
#: Optional per-sample channels and their trailing width.
OPTIONAL_CHANNELS: dict[str, int] = {"tau_spring": NUM_JOINTS, "contact": 2, "base_lin_vel": 3, "base_ang_vel": 3}
OPTIONAL_SCALARS: tuple[str, ...] = ("torque_limit_recorded", "motor_torque_limit")


class RolloutFormatError(InputError, ValueError):
    """A roll-out file does not follow the format (the one-line message names the field and the fix)."""


@dataclass
class Rollout:
    """A validated roll-out in memory (arrays as documented in the module docstring)."""

    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    dt: float
    added_mass: float = 0.0
    valid: np.ndarray | None = None
    fell: np.ndarray | None = None
    joint_names: tuple[str, ...] = JOINT_NAMES
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def __post_init__(self) -> None:
        if self.valid is None:
            self.valid = np.ones(np.shape(self.q)[:2], dtype=bool)
        if self.fell is None:
            self.fell = ~np.asarray(self.valid, dtype=bool).all(axis=1)
        arrays = self.to_arrays()
        validate_rollout(arrays)
        self.q = np.asarray(self.q, dtype=np.float64)
        self.qd = np.asarray(self.qd, dtype=np.float64)
        self.tau = np.asarray(self.tau, dtype=np.float64)
        self.valid = np.asarray(self.valid, dtype=bool)
        self.fell = np.asarray(self.fell, dtype=bool)
        self.dt = float(self.dt)
        self.added_mass = float(self.added_mass)
        self.joint_names = tuple(str(n) for n in self.joint_names)

    @property
    def motor_tau(self) -> np.ndarray:
        """The motors' share of ``tau``: all of it unless a spring was fitted while recording."""
        spring = self.extras.get("tau_spring")
        return self.tau if spring is None else self.tau - np.asarray(spring, dtype=np.float64)

    @property
    def num_robots(self) -> int:
        return int(self.q.shape[0])

    @property
    def num_samples(self) -> int:
        return int(self.q.shape[1])

    @property
    def duration_s(self) -> float:
        """Valid robot-time covered by complete steps, summed over robots [s]."""
        v = self.valid
        return float(np.sum(v[:, :-1] & v[:, 1:]) * self.dt)

    def to_arrays(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "q": self.q,
            "qd": self.qd,
            "tau": self.tau,
            "dt": self.dt,
            "joint_names": np.asarray(self.joint_names),
            "added_mass": self.added_mass,
            "valid": self.valid,
            "fell": self.fell,
        }
        out.update(self.extras)
        return out

    def subset(self, robots: np.ndarray | list[int]) -> Rollout:
        """The same roll-out restricted (and re-ordered) to the given robot indices."""
        idx = np.asarray(robots)
        extras = {
            k: (v[idx] if np.ndim(v) >= 1 and np.shape(v)[0] == self.num_robots else v)
            for k, v in self.extras.items()
        }
        return Rollout(
            q=self.q[idx], qd=self.qd[idx], tau=self.tau[idx], dt=self.dt, added_mass=self.added_mass,
            valid=self.valid[idx], fell=self.fell[idx], joint_names=self.joint_names, extras=extras,
            meta=dict(self.meta),
        )

SYNTHETIC_THETA_STAR = (0.3, 1.2, 0.8, 0.05, 0.45, -0.9)
"""The spring design (K_hr, K_hp, K_kn, q0_hr, q0_hp, q0_kn) a synthetic roll-out is built around by default."""
SYNTHETIC_SPIKE = 3.0
"""Size of the torque spikes of a synthetic roll-out [N·m]."""


def sidecar_path(npz_path: str | Path) -> Path:
    """The JSON provenance file next to a roll-out: ``mass_3.npz`` -> ``mass_3.json``."""
    return Path(npz_path).with_suffix(".json")


def write_sidecar(npz_path: str | Path, meta: Mapping[str, Any]) -> Path:
    """Write the provenance sidecar (checkpoint path, hash, config, seed, ...) as JSON."""
    path = sidecar_path(npz_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(dict(meta), indent=2, sort_keys=True, default=to_builtin) + "\n")
    tmp.replace(path)
    return path


def read_sidecar(npz_path: str | Path) -> dict[str, Any] | None:
    """Read the provenance sidecar; ``None`` if there is none."""
    path = sidecar_path(npz_path)
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise RolloutFormatError(f"sidecar {path} is not valid JSON ({err.msg} at line {err.lineno})") from None


def _scalar(arrays: Mapping[str, Any], name: str) -> float:
    v = np.asarray(arrays[name])
    if v.size != 1:
        raise RolloutFormatError(f"field '{name}' must be a scalar, got shape {v.shape}")
    try:
        x = float(v.reshape(()))
    except (TypeError, ValueError):
        raise RolloutFormatError(f"field '{name}' must be a number, got {v.dtype}") from None
    return x


def validate_rollout(arrays: Mapping[str, Any]) -> None:
    """Check roll-out arrays against the format; raise :class:`RolloutFormatError` on the first problem."""
    for name in REQUIRED_FIELDS:
        if name not in arrays:
            raise RolloutFormatError(
                f"roll-out lacks field '{name}'; the roll-out stage must save {', '.join(REQUIRED_FIELDS)}"
            )
    shapes = {}
    for name in ("q", "qd", "tau"):
        a = np.asarray(arrays[name])
        if a.dtype.kind not in "fiu":
            raise RolloutFormatError(f"field '{name}' must be a float array, got dtype {a.dtype}")
        if a.ndim != 3:
            raise RolloutFormatError(f"field '{name}' must have shape (robots, samples, 6), got {a.shape}")
        if a.shape[2] != NUM_JOINTS:
            raise RolloutFormatError(
                f"field '{name}' has {a.shape[2]} joints, expected {NUM_JOINTS} ({' '.join(JOINT_NAMES)})"
            )
        shapes[name] = a.shape
    if not shapes["q"] == shapes["qd"] == shapes["tau"]:
        raise RolloutFormatError(
            f"shapes disagree: q {shapes['q']}, qd {shapes['qd']}, tau {shapes['tau']}; all must be (R, T, 6)"
        )
    R, T, _ = shapes["q"]
    if R < 1:
        raise RolloutFormatError("field 'q' has no robots (R = 0)")
    if T < 2:
        raise RolloutFormatError(f"field 'q' has {T} samples; at least 2 are needed for one step's work")
    names = [str(n) for n in np.asarray(arrays["joint_names"]).reshape(-1)]
    if names != list(JOINT_NAMES):
        raise RolloutFormatError(
            f"field 'joint_names' is {names}; expected {list(JOINT_NAMES)} in this order (reorder the arrays)"
        )
    dt = _scalar(arrays, "dt")
    if not (math.isfinite(dt) and dt > 0.0):
        raise RolloutFormatError(f"field 'dt' = {dt} must be a finite number of seconds > 0")
    am = _scalar(arrays, "added_mass")
    if not (math.isfinite(am) and am >= 0.0):
        raise RolloutFormatError(f"field 'added_mass' = {am} must be a finite mass >= 0 kg added to the base")
    valid = arrays.get("valid")
    if valid is None:
        valid = np.ones((R, T), dtype=bool)
    valid = np.asarray(valid)
    if valid.shape != (R, T):
        raise RolloutFormatError(f"field 'valid' has shape {valid.shape}, expected (robots, samples) = {(R, T)}")
    if valid.dtype != bool:
        if valid.dtype.kind in "iu" and np.all((valid == 0) | (valid == 1)):
            valid = valid.astype(bool)
        else:
            raise RolloutFormatError(f"field 'valid' must be a bool mask, got dtype {valid.dtype}")
    if not valid.any():
        raise RolloutFormatError("field 'valid' marks no sample valid; nothing to evaluate")
    fell = arrays.get("fell")
    if fell is not None:
        fell = np.asarray(fell)
        if fell.shape != (R,):
            raise RolloutFormatError(f"field 'fell' has shape {fell.shape}, expected (robots,) = {(R,)}")
    for name in ("q", "qd", "tau"):
        a = np.asarray(arrays[name], dtype=np.float64)
        bad = ~np.isfinite(a) & valid[..., None]
        if bad.any():
            r, t, j = np.argwhere(bad)[0]
            raise RolloutFormatError(
                f"field '{name}' has {int(bad.sum())} NaN/inf values at valid samples (first: robot {r}, "
                f"sample {t}, joint {JOINT_NAMES[j]}); mark them invalid or fix the recording"
            )
    for name, width in OPTIONAL_CHANNELS.items():
        if name in arrays:
            a = np.asarray(arrays[name])
            if a.shape != (R, T, width):
                raise RolloutFormatError(f"field '{name}' has shape {a.shape}, expected {(R, T, width)}")
    for name in OPTIONAL_SCALARS:
        if name in arrays:
            _scalar(arrays, name)


def save_rollout(
    path: str | Path,
    rollout: Rollout | Mapping[str, Any],
    meta: Mapping[str, Any] | None = None,
    compressed: bool = False,
) -> Path:
    """Validate and write a roll-out ``.npz`` (atomically) and, if given, its JSON sidecar."""
    arrays = rollout.to_arrays() if isinstance(rollout, Rollout) else dict(rollout)
    validate_rollout(arrays)
    arrays = dict(arrays)
    arrays["joint_names"] = np.asarray([str(n) for n in np.asarray(arrays["joint_names"]).reshape(-1)])
    if "valid" in arrays:
        arrays["valid"] = np.asarray(arrays["valid"]).astype(bool)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    (np.savez_compressed if compressed else np.savez)(tmp, **arrays)
    tmp.replace(path)
    if meta is None and isinstance(rollout, Rollout) and rollout.meta:
        meta = rollout.meta
    if meta is not None:
        write_sidecar(path, meta)
    return path


def rollout_digest(rollout: Rollout) -> str:
    """SHA-256 identifying a roll-out: of its file when it was loaded from one, else of its arrays."""
    if rollout.path is not None and Path(rollout.path).is_file():
        h = hashlib.sha256()
        with open(rollout.path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()
    h = hashlib.sha256()
    for name in ("q", "qd", "tau", "valid"):
        h.update(np.ascontiguousarray(getattr(rollout, name)).tobytes())
    h.update(repr((rollout.dt, rollout.added_mass)).encode())
    return h.hexdigest()


def load_rollout(path: str | Path) -> Rollout:
    """Load and validate a roll-out ``.npz`` (and its sidecar into ``Rollout.meta``)."""
    path = Path(path)
    if not path.is_file():
        raise RolloutFormatError(f"roll-out file {path} does not exist; run the rollout stage first (make rollout)")
    fix = "re-record it (delete it and run make rollout) or point to a valid roll-out"
    if path.stat().st_size == 0:
        raise RolloutFormatError(f"roll-out file {path} is empty (0 bytes); {fix}")
    if not zipfile.is_zipfile(path):
        raise RolloutFormatError(f"roll-out file {path} is not an .npz archive (truncated or another format); {fix}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise RolloutFormatError(f"roll-out file {path} is damaged ({reason}); {fix}") from None
    try:
        validate_rollout(arrays)
    except RolloutFormatError as err:
        raise RolloutFormatError(f"{path.name}: {err}") from None
    extras = {k: v for k, v in arrays.items() if k in OPTIONAL_CHANNELS or k in OPTIONAL_SCALARS}
    return Rollout(
        q=arrays["q"], qd=arrays["qd"], tau=arrays["tau"], dt=float(arrays["dt"]),
        added_mass=float(arrays["added_mass"]), valid=arrays.get("valid"), fell=arrays.get("fell"),
        joint_names=tuple(str(n) for n in arrays["joint_names"]), extras=extras,
        meta=read_sidecar(path) or {}, path=path,
    )


def synthetic_rollout(
    n_robots: int = 50,
    duration_s: float = 10.0,
    rate_hz: float = 100.0,
    theta_star: np.ndarray | None = None,
    residual: float = 0.0,
    spike_fraction: float = 0.0,
    fall_fraction: float = 0.0,
    added_mass: float = 0.0,
    amplitude: np.ndarray | Sequence[float] | None = None,
    seed: int = 0,
) -> Rollout:
    r"""A gait-like roll-out whose torque a known spring cancels, for tests and benchmarks.

    Joint angles are two-harmonic oscillations about a crouched pose (HAA 0, HFE 0.4, KFE -0.8 rad; right HAA
    mirrored) at a per-robot stride frequency of 1.5-2.5 Hz and random phase. The recorded torque is

    .. math:: \tau_k = -K^*_j (q_k - q^*_{0,j}) + r_k,

    with the per-joint spring of ``theta_star`` (via :func:`~legged_design.design.params.theta_to_joint`) and a
    residual ``r_k`` (smooth random harmonics of std ``residual`` plus, for ``spike_fraction`` of the samples,
    spikes of 3 N m). With ``residual = spike_fraction = 0`` the spring at ``theta_star`` cancels the motor
    torque exactly at every sample. ``fall_fraction`` of the robots fall at a random time (later samples
    invalid, filled with NaN to exercise the masking). ``amplitude`` (6,) replaces the default first-harmonic
    amplitudes (HAA 0.08, HFE 0.35, KFE 0.45 rad); a small swing makes K and K q0 of a joint hard to tell apart.
    """
    rng = np.random.default_rng(seed)
    T = int(round(duration_s * rate_hz))
    dt = 1.0 / rate_hz
    t = np.arange(T) * dt
    if theta_star is None:
        theta_star = np.array(SYNTHETIC_THETA_STAR)
    K, q0 = theta_to_joint(np.asarray(theta_star, dtype=np.float64))
    pose = np.array([0.0, 0.4, -0.8, 0.0, 0.4, -0.8])
    amp1 = np.array([0.08, 0.35, 0.45, 0.08, 0.35, 0.45]) if amplitude is None else np.asarray(amplitude, float)
    amp2 = 0.3 * amp1
    f = rng.uniform(1.5, 2.5, size=(n_robots, 1, 1))
    phase = rng.uniform(0.0, 2 * np.pi, size=(n_robots, 1, 1))
    leg_shift = np.array([0.0, 0.0, 0.0, np.pi, np.pi, np.pi])  # legs alternate
    hsign = np.asarray(Q0_SIGN)  # the right leg swings as the mirror image of the left
    phi = 2 * np.pi * f * t[None, :, None] + phase + leg_shift
    q = pose + hsign * (amp1 * np.sin(phi) + amp2 * np.sin(2 * phi + 0.7))
    qd = hsign * 2 * np.pi * f * (amp1 * np.cos(phi) + 2 * amp2 * np.cos(2 * phi + 0.7))
    tau = -K * (q - q0)
    if residual > 0.0:
        fr = rng.uniform(0.5, 4.0, size=(n_robots, 1, 6, 3))
        ph = rng.uniform(0.0, 2 * np.pi, size=(n_robots, 1, 6, 3))
        r = np.sin(2 * np.pi * fr * t[None, :, None, None] + ph).sum(-1) * (residual / np.sqrt(1.5))
        tau = tau + r
    if spike_fraction > 0.0:
        spikes = rng.random(tau.shape) < spike_fraction
        tau = tau + spikes * rng.choice([-SYNTHETIC_SPIKE, SYNTHETIC_SPIKE], size=tau.shape)
    valid = np.ones((n_robots, T), dtype=bool)
    n_fall = int(round(fall_fraction * n_robots))
    for r_i in rng.choice(n_robots, size=n_fall, replace=False):
        k = int(rng.integers(T // 4, T - 2))
        valid[r_i, k:] = False
        q[r_i, k:] = np.nan
        qd[r_i, k:] = np.nan
        tau[r_i, k:] = np.nan
    return Rollout(
        q=q, qd=qd, tau=tau, dt=dt, added_mass=added_mass, valid=valid, fell=~valid.all(axis=1),
        meta={"source": "synthetic_rollout", "seed": seed, "theta_star": np.asarray(theta_star).tolist(),
              "residual": residual, "spike_fraction": spike_fraction},
    )
