"""Batched MuJoCo on MuJoCo Warp: the :class:`~legged_design.sim.batch_sim.BatchSim` interface a second time.

One ``mujoco_warp`` model and data hold all ``num_envs`` simulations as worlds. The attributes and methods are
those of ``BatchSim``, so :class:`~legged_design.envs.legged_env.LeggedEnv` runs unchanged on either:

- **State and derived fields** (``qpos``, ``qvel``, ``ctrl``, ``sensordata``, ``actuator_force``,
  ``qfrc_spring``, ``site_xpos``) are numpy arrays and torch tensors (``t_*``). On warp's CPU device they are
  views of the warp arrays themselves (``wp.to_torch``, no copies): a write is the next step's state. On a CUDA
  device the environment's numpy/torch side lives on the host, so they are pinned host mirrors: :meth:`step`,
  :meth:`forward`, :meth:`reset` and :meth:`set_const` upload the state, controls and per-world model fields
  before and download the state and derived fields after. The device arrays themselves are :attr:`wp_data`.
- **Per-world model fields** (:meth:`expand`) are the warp model's own batched ``(num_envs, ...)`` fields
  (``body_mass``, ``geom_friction``, ``actuator_forcerange``, ``jnt_stiffness``, ``qpos_spring`` and the
  constants :meth:`set_const` derives from the mass), so a write through the returned array is in the next step.
  The PEA spring is MuJoCo's passive joint spring τ = −K (q − q0), per world.
- **Precision**: MuJoCo Warp computes in float32; the arrays here are float32 (``mujoco.batch``: float64).
- **Divergence**: after each :meth:`step` a world whose qpos, qvel or qacc is non-finite or beyond MuJoCo's
  1e10 bound is reset to the model defaults (what MuJoCo does on its bad-qpos/qvel/qacc warnings) and reported.
- **Buffers**: contacts and constraint rows are sized from the model (:func:`derived_buffer_sizes`) unless
  ``sim.nconmax`` / ``sim.njmax`` are set; an overflow raises :class:`SimBufferError` naming the setting.
- **CUDA graph**: on a CUDA device the ``nstep`` substeps of a :meth:`step` call are captured once as one graph
  and replayed (re-captured when :meth:`expand` replaces a model field).

``mujoco_warp`` is an optional dependency (``pip install -e '.[warp]'``); it is imported when a ``WarpSim`` is
built, so the rest of the package never needs it.
"""

from __future__ import annotations

import copy
import importlib.util
from typing import Any

import mujoco
import numpy as np
import torch

from legged_design.errors import ConfigError, InputError

#: Model fields made per-world at construction: the ones the environment edits (added mass, friction, motor
#: envelope, PEA spring) and the constants ``set_const`` recomputes from the body masses, which must be per-world
#: too or every world would get world 0's (mujoco_warp writes as many rows as the output field has).
PER_WORLD_FIELDS: tuple[str, ...] = (
    "body_mass", "geom_friction", "actuator_forcerange", "jnt_stiffness", "qpos_spring",
    "body_subtreemass", "body_invweight0", "dof_invweight0", "tendon_invweight0", "actuator_acc0",
)

#: MuJoCo's bound on qpos, qvel and qacc (mjMAXVAL) beyond which it warns and resets a simulation.
_MAXVAL = 1e10

#: Most contacts mujoco_warp's narrow phase writes for one geom pair, by unordered pair of ``mjtGeom`` names
#: (its collision functions' output sizes). Pairs not listed get MuJoCo's per-pair bound, mjMAXCONPAIR = 50.
_PAIR_CONTACTS: dict[frozenset[str], int] = {
    frozenset({"PLANE", "SPHERE"}): 1,
    frozenset({"PLANE", "CAPSULE"}): 2,
    frozenset({"PLANE", "ELLIPSOID"}): 1,
    frozenset({"PLANE", "CYLINDER"}): 4,
    frozenset({"PLANE", "BOX"}): 8,
    frozenset({"SPHERE"}): 1,
    frozenset({"SPHERE", "CAPSULE"}): 1,
    frozenset({"SPHERE", "BOX"}): 1,
    frozenset({"SPHERE", "CYLINDER"}): 1,
    frozenset({"CAPSULE"}): 2,
    frozenset({"CAPSULE", "BOX"}): 2,
    frozenset({"BOX"}): 8,
}
_MAXCONPAIR = 50

# mjtEq: constraint rows per equality type (connect 3, weld 6, joint / tendon / distance 1); flex: fallback
_EQ_ROWS = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6, int(mujoco.mjtEq.mjEQ_JOINT): 1,
            int(mujoco.mjtEq.mjEQ_TENDON): 1}


class SimBufferError(InputError, RuntimeError):
    """A contact or constraint buffer of the warp backend overflowed: the message names the setting to raise."""


def warp_available() -> str | None:
    """None when ``mujoco_warp`` and ``warp`` import; otherwise why not (for test skips and errors)."""
    for name in ("warp", "mujoco_warp"):
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a broken or blocked installation
            found = False
        if not found:
            return f"{name} is not installed (pip install -e '.[warp]')"
    return None


def _import_warp() -> tuple[Any, Any]:
    reason = warp_available()
    if reason is not None:
        raise ConfigError(f"sim.backend=warp: {reason}; or use sim.backend=mujoco_batch")
    import warp as wp

    # before mujoco_warp initialises warp: no banner and no line per compiled module in every stage's output
    # (the first build on a cold kernel cache compiles for a minute or more; later ones load from the cache)
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
    import mujoco_warp as mjw

    return wp, mjw


def _collision_pairs(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """Geom pairs that may collide: MuJoCo's contype/conaffinity, same-weld and parent filters, the explicit
    ``<pair>`` elements and ``<exclude>`` body pairs."""
    weld = model.body_weldid
    parent = model.body_parentid
    filterparent = not (model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT)
    excluded = {frozenset((int(s >> 16), int(s & 0xFFFF))) for s in model.exclude_signature}
    contype, conaffinity = model.geom_contype, model.geom_conaffinity
    pairs = set()
    for i in range(model.ngeom):
        for j in range(i + 1, model.ngeom):
            bi, bj = weld[model.geom_bodyid[i]], weld[model.geom_bodyid[j]]
            if bi == bj:
                continue
            if filterparent and bi != 0 and bj != 0 and (weld[parent[bi]] == bj or weld[parent[bj]] == bi):
                continue
            if frozenset((int(model.geom_bodyid[i]), int(model.geom_bodyid[j]))) in excluded:
                continue
            if (contype[i] & conaffinity[j]) or (contype[j] & conaffinity[i]):
                pairs.add((i, j))
    for g1, g2 in zip(model.pair_geom1, model.pair_geom2, strict=True):
        pairs.add((int(min(g1, g2)), int(max(g1, g2))))
    return sorted(pairs)


def derived_buffer_sizes(model: mujoco.MjModel) -> tuple[int, int]:
    """Per-world contact and constraint-row capacities that no state of ``model`` can exceed.

    nconmax: over every geom pair that may collide, the most contacts the narrow phase writes for its types.
    njmax: the rows of those contacts (pyramidal cone 2 (condim − 1), elliptic condim), two per limited hinge or
    slide joint and tendon (both sides of a narrow range), one per limited ball joint, one per DOF or tendon with
    friction loss, and each equality constraint's rows.
    """
    types = [mujoco.mjtGeom(t).name.removeprefix("mjGEOM_") for t in model.geom_type]
    elliptic = model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    nconmax = njmax = 0
    for i, j in _collision_pairs(model):
        ncon = _PAIR_CONTACTS.get(frozenset({types[i], types[j]}), _MAXCONPAIR)
        condim = int(max(model.geom_condim[i], model.geom_condim[j]))
        rows = condim if elliptic else (1 if condim == 1 else 2 * (condim - 1))
        nconmax += ncon
        njmax += ncon * rows
    hinge_slide = np.isin(model.jnt_type, [mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE])
    ball = model.jnt_type == mujoco.mjtJoint.mjJNT_BALL
    limited = model.jnt_limited.astype(bool)
    njmax += 2 * int(np.count_nonzero(limited & hinge_slide)) + int(np.count_nonzero(limited & ball))
    njmax += int(np.count_nonzero(model.dof_frictionloss > 0))
    njmax += 2 * int(np.count_nonzero(model.tendon_limited)) + int(np.count_nonzero(model.tendon_frictionloss > 0))
    njmax += sum(_EQ_ROWS.get(int(t), 6 * model.nv) for t in model.eq_type)
    return max(nconmax, 1), max(njmax, 1)


class WarpSim:
    """``num_envs`` simulations of one model as the worlds of one MuJoCo Warp model.

    Args:
        model: the compiled model, already configured (control law, torque limits). It is not modified later.
        num_envs: number of simulations (worlds).
        device: warp device, ``cpu`` or ``cuda[:i]``.
        nconmax: contacts per world; 0 derives it from the model (:func:`derived_buffer_sizes`).
        njmax: constraint rows per world; 0 derives it.
        mirror: keep host copies of the arrays and transfer them around every call (always on a CUDA device;
            on the CPU only to test that path).
    """

    backend = "warp"

    def __init__(self, model: mujoco.MjModel, num_envs: int, device: str = "cpu", nconmax: int = 0,
                 njmax: int = 0, mirror: bool = False) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs={num_envs} must be at least 1")
        for name, value in (("sim.nconmax", nconmax), ("sim.njmax", njmax)):
            if value < 0:
                raise ConfigError(f"{name}={value} must be >= 0 (0: derived from the model)")
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        try:
            self._device = wp.get_device(device)
        except (RuntimeError, ValueError) as err:
            raise ConfigError(f"sim.device={device!r} is not a warp device here ({err}); use cpu or cuda:0") from err
        self.device = str(self._device)
        self.model = model
        self.num_envs = num_envs
        self.dt = float(model.opt.timestep)
        derived = derived_buffer_sizes(model)
        self.nconmax = int(nconmax) or derived[0]
        self.njmax = int(njmax) or derived[1]
        self._mirror = bool(mirror) or self._device.is_cuda
        with wp.ScopedDevice(self._device):
            batch_sizes = {name: num_envs for name in PER_WORLD_FIELDS}
            self._m = mjw.put_model(model, batch_sizes=batch_sizes)
            # overflows raise SimBufferError below; the kernels' own prints would repeat per step
            self._m.opt.warn_overflow = 0
            data = mujoco.MjData(model)
            self._d = mjw.put_data(model, data, nworld=num_envs, nconmax=self.nconmax, njmax=self.njmax)
        self._graphs: dict[int, Any] = {}

        # host side: views (CPU) or pinned mirrors (CUDA) of the state, derived fields and model fields
        self._inputs: list[tuple[Any, Any]] = []  # (device array, host array) uploaded before a call
        self._outputs: list[tuple[Any, Any]] = []  # downloaded after
        self.qpos = self._host("qpos", writable=True)
        self.qvel = self._host("qvel", writable=True)
        self.ctrl = self._host("ctrl", writable=True)
        self.sensordata = self._host("sensordata")
        self.actuator_force = self._host("actuator_force")
        self.qfrc_spring = self._host("qfrc_spring")
        self.site_xpos = self._host("site_xpos")
        self._qacc = wp.to_torch(self._d.qacc)  # device side, for the divergence check only
        self.t_qpos = torch.from_numpy(self.qpos)
        self.t_qvel = torch.from_numpy(self.qvel)
        self.t_ctrl = torch.from_numpy(self.ctrl)
        self.t_sensordata = torch.from_numpy(self.sensordata)
        self.t_actuator_force = torch.from_numpy(self.actuator_force)
        self.t_qfrc_spring = torch.from_numpy(self.qfrc_spring)
        self._expanded: dict[str, np.ndarray] = {}
        self.num_diverged = 0
        """Total number of simulations found diverged since construction."""

    # ------------------------------------------------------------------ host views / mirrors
    def _pair(self, array: Any) -> tuple[Any, np.ndarray]:
        """A host copy of warp ``array`` (pinned on a CUDA device) and its numpy view (mirror mode)."""
        wp = self._wp
        host = wp.empty(array.shape, dtype=array.dtype, device="cpu", pinned=self._device.is_cuda)
        wp.copy(host, array)
        return host, wp.to_torch(host).numpy()

    def _host(self, name: str, writable: bool = False) -> np.ndarray:
        array = getattr(self._d, name)
        if not self._mirror:
            return self._wp.to_torch(array).numpy()
        host, view = self._pair(array)
        (self._inputs if writable else self._outputs).append((array, host))
        if writable:
            self._outputs.append((array, host))
        return view

    def _upload(self) -> None:
        if self._mirror:
            for device_array, host in self._inputs:
                self._wp.copy(device_array, host)

    def _download(self) -> None:
        if self._mirror:
            for device_array, host in self._outputs:
                self._wp.copy(host, device_array)
            self._wp.synchronize_device(self._device)

    @property
    def wp_model(self) -> Any:
        """The ``mujoco_warp.Model`` (device arrays)."""
        return self._m

    @property
    def wp_data(self) -> Any:
        """The ``mujoco_warp.Data`` (device arrays; on the CPU the same memory as the numpy views)."""
        return self._d

    # ------------------------------------------------------------------ stepping
    def step(self, nstep: int = 1) -> np.ndarray:
        """Advance every simulation by ``nstep`` physics substeps.

        Returns:
            Ids of simulations that diverged during the call (empty when all is well); they have been reset to
            the model defaults, and the caller must reset them properly.

        Raises:
            SimBufferError: a world needed more contacts or constraint rows than allocated.
        """
        wp, mjw = self._wp, self._mjw
        self._upload()
        with wp.ScopedDevice(self._device):
            if self._device.is_cuda:
                graph = self._graphs.get(nstep)
                if graph is None:
                    with wp.ScopedCapture() as capture:
                        for _ in range(nstep):
                            mjw.step(self._m, self._d)
                    graph = self._graphs[nstep] = capture.graph
                wp.capture_launch(graph)
            else:
                for _ in range(nstep):
                    mjw.step(self._m, self._d)
            self._check_overflow()
            ids = self._diverged()
            if len(ids):
                self._reset_worlds(ids)
                self.num_diverged += len(ids)
        self._download()
        return ids

    def forward(self, ids: np.ndarray | None = None, stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        """Recompute derived fields at the current state.

        Every world is recomputed (mujoco_warp has no per-world forward); worlds outside ``ids`` are at the state
        their last derived fields came from, so only their derived fields describe the current state now.
        ``mjSTAGE_POS`` computes the kinematics (body, geom and site poses); any later stage all of mj_forward.
        """
        if stage == mujoco.mjtStage.mjSTAGE_NONE:
            return
        self._upload()
        with self._wp.ScopedDevice(self._device):
            if stage == mujoco.mjtStage.mjSTAGE_POS:
                self._mjw.kinematics(self._m, self._d)
            else:
                self._mjw.forward(self._m, self._d)
        self._download()

    def reset(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
              stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        """Reset simulations ``ids`` to the given state (controls and warm starts cleared), then compute the
        forward stages up to ``stage`` (see :meth:`forward`)."""
        if len(ids) == 0:
            return
        ids = np.asarray(ids)
        self._upload()
        with self._wp.ScopedDevice(self._device):
            self._reset_worlds(ids)
        self._download()
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.forward(ids, stage=stage)

    def _reset_worlds(self, ids: np.ndarray) -> None:
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ids] = True
        self._mjw.reset_data(self._m, self._d, self._wp.array(mask, dtype=bool))

    # ------------------------------------------------------------------ snapshots (benchmarks)
    def snapshot(self) -> dict[str, np.ndarray]:
        """Copies of the integration state (qpos, qvel, ctrl, warm start, time) of every simulation."""
        self._upload()
        return {name: getattr(self._d, name).numpy().copy() for name in ("qpos", "qvel", "ctrl", "act",
                                                                         "qacc_warmstart", "time")}

    def restore(self, snapshot: dict[str, np.ndarray]) -> None:
        """Set the integration state saved by :meth:`snapshot`."""
        for name, value in snapshot.items():
            getattr(self._d, name).assign(value)
        self._download()

    # ------------------------------------------------------------------ per-environment model fields
    def expand(self, name: str) -> np.ndarray:
        """Live ``(num_envs, ...)`` per-simulation values of model field ``name``: writes land in the warp model
        (directly on the CPU, uploaded before the next call on a CUDA device)."""
        if name in self._expanded:
            return self._expanded[name]
        field = getattr(self._m, name, None)
        if field is None or not hasattr(field, "shape"):
            raise ConfigError(f"model field {name!r} is not an array of the warp model")
        if field.shape[0] != self.num_envs:
            if field.shape[0] != 1:
                raise ConfigError(f"model field {name!r} has shape {field.shape}: not a per-world field")
            wp = self._wp
            tiled = np.repeat(field.numpy(), self.num_envs, axis=0)
            field = wp.array(tiled, dtype=field.dtype, device=self._device)
            setattr(self._m, name, field)
            self._graphs.clear()  # the captured graphs read the replaced array
        if not self._mirror:
            view = self._wp.to_torch(field).numpy()
        else:
            host, view = self._pair(field)
            self._inputs.append((field, host))
        self._expanded[name] = view
        return view

    def set_joint_springs(self, joint_ids: np.ndarray, stiffness: np.ndarray, rest_angle: np.ndarray,
                          ids: np.ndarray | None = None) -> None:
        """Passive joint springs τ = −K (q − q0) on hinge joints ``joint_ids``, per simulation.

        ``stiffness`` and ``rest_angle`` broadcast to (len(ids) or num_envs, len(joint_ids)). mujoco_warp reads
        both fields at every substep, so no constants need recomputing.
        """
        joint_ids = np.asarray(joint_ids)
        qadr = self.model.jnt_qposadr[joint_ids]
        rows = np.arange(self.num_envs) if ids is None else np.asarray(ids)
        # np.ix_: the (rows x joints) block, not the pairs (rows[i], joints[i])
        self.expand("jnt_stiffness")[np.ix_(rows, joint_ids)] = stiffness
        self.expand("qpos_spring")[np.ix_(rows, qadr)] = rest_angle

    def set_const(self, ids: np.ndarray | None = None) -> None:
        """Recompute constants derived from edited model fields (e.g. after a body mass change).

        mujoco_warp recomputes all worlds; for unchanged ones that gives the same constants.
        """
        self._upload()
        with self._wp.ScopedDevice(self._device):
            self._mjw.set_const(self._m, self._d)
        self._download()
        if self._mirror:  # the derived constants changed on the device: refresh their host copies
            for name in self._expanded:
                for device_array, host in self._inputs:
                    if device_array is getattr(self._m, name):
                        self._wp.copy(host, device_array)

    # ------------------------------------------------------------------ single-environment access
    def get_model(self, env_id: int) -> mujoco.MjModel:
        """A copy of the model with simulation ``env_id``'s per-world fields."""
        model = copy.copy(self.model)
        for name in PER_WORLD_FIELDS:
            target = getattr(model, name, None)
            if target is not None and target.size:
                target[...] = getattr(self._m, name).numpy()[env_id].reshape(target.shape)
        for name in self._expanded:
            if name not in PER_WORLD_FIELDS and hasattr(model, name):
                target = getattr(model, name)
                target[...] = getattr(self._m, name).numpy()[env_id].reshape(target.shape)
        return model

    def get_data(self, env_id: int, data: mujoco.MjData | None = None) -> mujoco.MjData:
        """One simulation's MjData with derived fields recomputed by MuJoCo (for rendering or inspection)."""
        model = self.get_model(env_id)
        if data is None:
            data = mujoco.MjData(model)
        data.qpos[:] = self.qpos[env_id]
        data.qvel[:] = self.qvel[env_id]
        data.ctrl[:] = self.ctrl[env_id]
        data.time = float(self._d.time.numpy()[env_id])
        mujoco.mj_forward(model, data)
        return data

    # ------------------------------------------------------------------ checks
    def _check_overflow(self) -> None:
        OverflowType = self._mjw.OverflowType  # noqa: N806 (the optional dependency's enum)
        flags = int(np.bitwise_or.reduce(self._d.overflow.numpy()))
        if not flags:
            return
        self._d.overflow.zero_()
        if flags & (OverflowType.NEFC | OverflowType.NJMAX_NNZ):
            raise SimBufferError(f"constraint rows overflowed sim.njmax={self.njmax} (derived: "
                                 f"{derived_buffer_sizes(self.model)[1]}); raise sim.njmax")
        if flags & (OverflowType.BROADPHASE | OverflowType.NARROWPHASE | OverflowType.CCD):
            raise SimBufferError(f"contacts overflowed sim.nconmax={self.nconmax} (derived: "
                                 f"{derived_buffer_sizes(self.model)[0]}); raise sim.nconmax")
        # solver iteration limits (ITERATIONS, LS_ITERATIONS) are not errors: MuJoCo stops there too

    def _diverged(self) -> np.ndarray:
        qpos, qvel = self._wp.to_torch(self._d.qpos), self._wp.to_torch(self._d.qvel)
        bad = torch.zeros(self.num_envs, dtype=torch.bool, device=qpos.device)
        for x in (qpos, qvel, self._qacc):
            bad |= ~(x.abs() <= _MAXVAL).all(dim=1)  # NaN compares False: caught too
        return bad.nonzero().flatten().cpu().numpy().astype(np.int64)
