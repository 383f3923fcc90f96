"""Batched MuJoCo on the CPU: one object owning a :class:`mujoco.batch.Batch`.

The batch steps all environments on MuJoCo's own thread pool with the GIL released. State and derived fields
are exposed as numpy views of the batch's rows and as torch tensors that share their memory (no copies): a
write to ``sim.qpos`` is the next step's state, and ``sim.t_qpos`` sees the same numbers. The torch side is what
the environment uses, on :attr:`BatchSim.torch_device` (the CPU), so that one torch code path serves both
backends; the numpy side is for tests and inspection.

Per-environment model fields (added base mass, friction, PEA spring stiffness and rest angle) are expanded on
first use (:meth:`BatchSim.field`, :meth:`BatchSim.expand`). Diverged simulations (non-finite state, or MuJoCo's
bad-qpos/qvel/qacc warnings, after which MuJoCo itself resets the data) are reported by :meth:`BatchSim.step` as
a mask, so that the environment can reset them and count them, instead of crashing a long run.

The substep program of :mod:`legged_design.sim.drive` (motor envelope, velocity law, records) runs here in numpy
between single-substep calls of the batch; without one the substeps of a call run back to back inside MuJoCo.

This is the boundary of the simulation backends: the environment only uses the attributes and methods defined
here, and :class:`legged_design.sim.warp_sim.WarpSim` implements them a second time on MuJoCo Warp
(``sim.backend``, :func:`legged_design.sim.make_sim`).
"""

from __future__ import annotations

import warnings
from typing import Any

import mujoco
import numpy as np
import torch
from mujoco import batch as mjbatch

from legged_design.sim.drive import BINDING_EPS, RECORD_NAMES, DriveSpec, SubstepProgram

# Warnings after which MuJoCo has reset the simulation's data: the episode is lost.
_DIVERGENCE_WARNINGS = np.array([int(w) for w in (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)])


def _torch_view(array: np.ndarray) -> torch.Tensor:
    """A torch tensor sharing ``array``'s memory (read-only outputs included: torch warns, we never write)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return torch.from_numpy(array)


def host_ids(ids: Any) -> np.ndarray | None:
    """Simulation ids as a numpy integer array (None stays None): from a CPU tensor, a list or an array."""
    if ids is None:
        return None
    if isinstance(ids, torch.Tensor):
        return ids.numpy() if ids.device.type == "cpu" else ids.cpu().numpy()
    return np.asarray(ids, dtype=np.int64)


class BatchSim(SubstepProgram):
    """``num_envs`` simulations of one model, stepped together.

    Args:
        model: the compiled model, already configured (control law, torque limits). It is not modified later.
        num_envs: number of simulations.
        num_threads: threads of the batch's pool; 0 uses all cores.
    """

    backend = "mujoco_batch"
    device = "cpu"
    torch_device = torch.device("cpu")
    dtype = torch.float64
    """Precision of the state (``mujoco.batch`` computes in float64)."""

    def __init__(self, model: mujoco.MjModel, num_envs: int, num_threads: int = 0) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs={num_envs} must be at least 1")
        self.model = model
        self.num_envs = num_envs
        self.batch = mjbatch.Batch(model, num_envs, nthread=num_threads)
        self.dt = float(model.opt.timestep)
        # state (writable views of the state rows)
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.ctrl = self.batch.bind("ctrl")
        # derived fields (read-only; after step() they describe the last substep's start)
        self.sensordata = self.batch.bind("sensordata")
        self.actuator_force = self.batch.bind("actuator_force")
        self.qfrc_spring = self.batch.bind("qfrc_spring")
        self.site_xpos = self.batch.bind("site_xpos")
        self.t_qpos = _torch_view(self.qpos)
        self.t_qvel = _torch_view(self.qvel)
        self.t_ctrl = _torch_view(self.ctrl)
        self.t_sensordata = _torch_view(self.sensordata)
        self.t_actuator_force = _torch_view(self.actuator_force)
        self.t_qfrc_spring = _torch_view(self.qfrc_spring)
        self.t_site_xpos = _torch_view(self.site_xpos)
        self._fields: dict[str, torch.Tensor] = {}
        self._warning_counts = self._divergence_counts()
        self.num_diverged = 0
        """Total number of simulations found diverged since construction."""
        # substep program (legged_design.sim.drive)
        self._drive: DriveSpec | None = None
        self._record = False
        self._records: dict[str, np.ndarray] = {}
        self._action = np.zeros((num_envs, model.nu))
        self.drive_action = _torch_view(self._action)
        """Input of the velocity law, (N, nu): the (clipped) policy action."""
        self._bound = np.zeros(num_envs)
        self._bound_substeps = 0

    # ------------------------------------------------------------------ stepping
    def step(self, nstep: int = 1, check: bool = True) -> torch.Tensor:
        """Advance every simulation by ``nstep`` physics substeps (running the substep program between them).

        Returns:
            Mask ``(N,)`` of the simulations that diverged during the call (none when all is well). Their state is
            whatever MuJoCo left (its own reset to the model defaults, or the pre-call state after an error); the
            caller must reset them. ``check`` is accepted for the interface of :meth:`status`: this backend finds
            everything on the host and has nothing left to check.
        """
        if self._drive is None or not (self._drive.between_substeps or self._record):
            bad = self._step_batch(nstep)
        else:
            bad = self._drive_substeps(nstep)
        return torch.from_numpy(bad)

    def _step_batch(self, nstep: int) -> np.ndarray:
        failed = np.empty(0, dtype=np.int64)
        try:
            self.batch.step(nstep=nstep)
        except mjbatch.SimulationError as err:
            failed = np.asarray(err.ids, dtype=np.int64)
        return self._collect_diverged(failed)

    def _drive_substeps(self, nstep: int) -> np.ndarray:
        """The substep program in numpy (``legged_design.sim.drive``), one batch call per substep."""
        spec = self._drive
        vadr, qadr = spec.dof_adr, spec.qpos_adr
        envelope, law = spec.envelope, spec.velocity_law
        records = self._substep_buffers(nstep) if self._record else None
        forcerange = self.expand("actuator_forcerange") if envelope is not None else None
        bad = np.zeros(self.num_envs, dtype=bool)
        qd_prev = self.qvel[:, vadr]  # fancy indexing: a copy
        for k in range(nstep):
            qd0 = self.qvel[:, vadr]
            if records is not None:
                records["q"][k] = self.qpos[:, qadr]
                records["qd"][k] = qd0
            if envelope is not None:
                lo, hi = envelope.bounds(qd0)
                forcerange[..., 0] = lo
                forcerange[..., 1] = hi
            if law is not None:
                self.ctrl[:] = law.torque(self._action, qd0, qd_prev)
            bad |= self._step_batch(1)
            if envelope is not None:
                limit = envelope.torque_limit
                force = self.actuator_force
                tight_hi = (hi < limit - BINDING_EPS) & (force >= hi - BINDING_EPS)
                tight_lo = (lo > -limit + BINDING_EPS) & (force <= lo + BINDING_EPS)
                self._bound += np.count_nonzero(tight_hi | tight_lo, axis=1)
                self._bound_substeps += 1
            if records is not None:
                records["tau"][k] = self.actuator_force
                records["tau_spring"][k] = self.qfrc_spring[:, vadr]
            qd_prev = qd0
        return bad

    def status(self) -> torch.Tensor:
        """Flags of the last step still to be judged on the host (:meth:`check_status`): none on this backend."""
        return torch.zeros(0, dtype=torch.float32, device=self.torch_device)

    def check_status(self, status: torch.Tensor) -> None:
        """Raise for the flags of :meth:`status` read on the host: nothing to raise on this backend."""

    def forward(self, ids: Any = None, stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        """Recompute derived fields (kinematics, contacts, sensors) at the current state."""
        self.batch.forward(host_ids(ids), stage=stage)

    def reset(self, ids: Any, qpos: Any, qvel: Any, stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        """Reset simulations ``ids`` to the given state (controls and warm starts cleared), then compute the
        forward stages up to ``stage`` (by default all of mj_forward). ``qpos`` and ``qvel`` are tensors or
        arrays, one row per id."""
        rows = host_ids(ids)
        if len(rows) == 0:
            return
        self.batch.reset(rows, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[rows] = qpos.numpy() if isinstance(qpos, torch.Tensor) else qpos
        self.qvel[rows] = qvel.numpy() if isinstance(qvel, torch.Tensor) else qvel
        self.batch.forward(rows, stage=stage)

    # ------------------------------------------------------------------ substep program
    def configure_drive(self, spec: DriveSpec | None) -> None:
        """Run ``spec`` (``legged_design.sim.drive``) between the substeps of every later :meth:`step`."""
        self._drive = spec

    def _substep_buffers(self, nstep: int) -> dict[str, np.ndarray]:
        nj = len(self._drive.dof_adr)
        if not self._records or self._records["q"].shape[0] != nstep:
            self._records = {name: np.zeros((nstep, self.num_envs, nj)) for name in RECORD_NAMES}
        return self._records

    def substep_records(self) -> dict[str, torch.Tensor]:
        """The last :meth:`step`'s records (``q``, ``qd`` at each substep's start, ``tau``, ``tau_spring`` applied
        during it), each ``(nstep, N, nj)``; overwritten by the next step."""
        return {name: _torch_view(value) for name, value in self._records.items()}

    def envelope_counts(self, reset: bool = True) -> tuple[np.ndarray, int]:
        """Per simulation, the joint-substeps at which the envelope bound the motor torque, and the substeps
        counted, since the last reset of the counts."""
        out = (self._bound.copy(), self._bound_substeps)
        if reset:
            self._bound[:] = 0.0
            self._bound_substeps = 0
        return out

    # ------------------------------------------------------------------ snapshots (benchmarks)
    def snapshot(self) -> np.ndarray:
        """A copy of the full state of every simulation."""
        return self.batch.state.copy()

    def restore(self, snapshot: np.ndarray) -> None:
        """Set the state saved by :meth:`snapshot`."""
        self.batch.state[:] = snapshot

    # ------------------------------------------------------------------ per-environment model fields
    def expand(self, name: str) -> np.ndarray:
        """Live ``(num_envs, ...)`` per-simulation values of model field ``name`` (see mujoco.batch)."""
        return self.batch.expand(name)

    def field(self, name: str) -> torch.Tensor:
        """:meth:`expand` as a torch tensor sharing its memory."""
        view = self._fields.get(name)
        if view is None:
            view = self._fields[name] = _torch_view(self.expand(name))
        return view

    def set_joint_springs(self, joint_ids: Any, stiffness: Any, rest_angle: Any, ids: Any = None) -> None:
        """Passive joint springs τ = −K (q − q0) on hinge joints ``joint_ids``, per simulation.

        ``stiffness`` and ``rest_angle`` (tensors or arrays) broadcast to (len(ids) or num_envs, len(joint_ids)).
        MuJoCo applies them at every substep from the measured angle (``qfrc_spring``).
        """
        joint_ids = host_ids(joint_ids)
        qadr = self.model.jnt_qposadr[joint_ids]
        rows = host_ids(ids)
        stiffness = stiffness.numpy() if isinstance(stiffness, torch.Tensor) else stiffness
        rest_angle = rest_angle.numpy() if isinstance(rest_angle, torch.Tensor) else rest_angle
        every = np.arange(self.num_envs) if rows is None else rows
        # np.ix_: the (rows x joints) block, not the pairs (rows[i], joints[i])
        self.expand("jnt_stiffness")[np.ix_(every, joint_ids)] = stiffness
        self.expand("qpos_spring")[np.ix_(every, qadr)] = rest_angle
        self.set_const(rows)

    def set_const(self, ids: Any = None) -> None:
        """Recompute constants derived from edited model fields (e.g. after a body mass change)."""
        self.batch.set_const(host_ids(ids))

    # ------------------------------------------------------------------ single-environment access
    def get_model(self, env_id: int) -> mujoco.MjModel:
        return self.batch.get_model(env_id)

    def get_data(self, env_id: int, data: mujoco.MjData | None = None) -> mujoco.MjData:
        """One simulation's MjData with derived fields recomputed (for rendering or inspection)."""
        model = self.batch.get_model(env_id)
        data = self.batch.get_data(env_id, data)
        mujoco.mj_forward(model, data)
        return data

    # ------------------------------------------------------------------ divergence
    def _divergence_counts(self) -> np.ndarray:
        # mjWarningStat rows are (lastinfo, number)
        return self.batch.warning[:, _DIVERGENCE_WARNINGS, 1].sum(axis=1)

    def _collect_diverged(self, failed: np.ndarray) -> np.ndarray:
        counts = self._divergence_counts()
        rose = counts != self._warning_counts
        self._warning_counts = counts
        # MuJoCo checks every step for non-finite or huge qpos/qvel/qacc, warns and resets the data: the
        # warning counters catch those without scanning the state here.
        bad = rose
        if len(failed):
            bad[failed] = True
        self.num_diverged += int(np.count_nonzero(bad))
        return bad
