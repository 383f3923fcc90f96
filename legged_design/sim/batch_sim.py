"""Batched MuJoCo on the CPU: one object owning a :class:`mujoco.batch.Batch`.

The batch steps all environments on MuJoCo's own thread pool with the GIL released. State and derived fields
are exposed as numpy views of the batch's rows and as torch tensors that share their memory (no copies): a
write to ``sim.qpos`` is the next step's state, and ``sim.t_qpos`` sees the same numbers.

Per-environment model fields (added base mass, friction, PEA spring stiffness and rest angle) are expanded on
first use. Diverged simulations (non-finite state, or MuJoCo's bad-qpos/qvel/qacc warnings, after which MuJoCo
itself resets the data) are reported by :meth:`BatchSim.step` so that the environment can reset them and count
them, instead of crashing a long run.

This is the boundary of the simulation backends: the environment only uses the attributes and methods defined
here, and :class:`legged_design.sim.warp_sim.WarpSim` implements them a second time on MuJoCo Warp
(``sim.backend``, :func:`legged_design.sim.make_sim`).
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import torch
from mujoco import batch as mjbatch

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


class BatchSim:
    """``num_envs`` simulations of one model, stepped together.

    Args:
        model: the compiled model, already configured (control law, torque limits). It is not modified later.
        num_envs: number of simulations.
        num_threads: threads of the batch's pool; 0 uses all cores.
    """

    backend = "mujoco_batch"
    device = "cpu"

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
        self._warning_counts = self._divergence_counts()
        self.num_diverged = 0
        """Total number of simulations found diverged since construction."""

    # ------------------------------------------------------------------ stepping
    def step(self, nstep: int = 1) -> np.ndarray:
        """Advance every simulation by ``nstep`` physics substeps.

        Returns:
            Ids of simulations that diverged during the call (empty when all is well). Their state is whatever
            MuJoCo left (its own reset to the model defaults, or the pre-call state after an error); the caller
            must reset them.
        """
        failed = np.empty(0, dtype=np.int64)
        try:
            self.batch.step(nstep=nstep)
        except mjbatch.SimulationError as err:
            failed = np.asarray(err.ids, dtype=np.int64)
        return self._collect_diverged(failed)

    def forward(self, ids: np.ndarray | None = None, stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        """Recompute derived fields (kinematics, contacts, sensors) at the current state."""
        self.batch.forward(ids, stage=stage)

    def reset(self, ids: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
              stage: int = mujoco.mjtStage.mjSTAGE_ACC) -> None:
        """Reset simulations ``ids`` to the given state (controls and warm starts cleared), then compute the
        forward stages up to ``stage`` (by default all of mj_forward)."""
        if len(ids) == 0:
            return
        self.batch.reset(ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.qpos[ids] = qpos
        self.qvel[ids] = qvel
        self.batch.forward(ids, stage=stage)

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

    def set_joint_springs(self, joint_ids: np.ndarray, stiffness: np.ndarray, rest_angle: np.ndarray,
                          ids: np.ndarray | None = None) -> None:
        """Passive joint springs τ = −K (q − q0) on hinge joints ``joint_ids``, per simulation.

        ``stiffness`` and ``rest_angle`` broadcast to (len(ids) or num_envs, len(joint_ids)). MuJoCo applies
        them at every substep from the measured angle (``qfrc_spring``).
        """
        joint_ids = np.asarray(joint_ids)
        qadr = self.model.jnt_qposadr[joint_ids]
        rows = np.arange(self.num_envs) if ids is None else np.asarray(ids)
        # np.ix_: the (rows x joints) block, not the pairs (rows[i], joints[i])
        self.expand("jnt_stiffness")[np.ix_(rows, joint_ids)] = stiffness
        self.expand("qpos_spring")[np.ix_(rows, qadr)] = rest_angle
        self.set_const(None if ids is None else np.asarray(ids))

    def set_const(self, ids: np.ndarray | None = None) -> None:
        """Recompute constants derived from edited model fields (e.g. after a body mass change)."""
        self.batch.set_const(ids)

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
        ids = np.flatnonzero(bad)
        self.num_diverged += len(ids)
        return ids
