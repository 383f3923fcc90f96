"""Simulation backends behind one interface (the attributes and methods of :class:`BatchSim`).

``sim.backend`` picks one (:data:`BACKENDS`): ``mujoco_batch`` (default, MuJoCo's CPU batch) or ``warp``
(MuJoCo Warp; CPU or CUDA device, optional dependency). :func:`make_sim` builds it from the ``sim`` config.

The interface is torch on the backend's device (``torch_device``): state and derived fields as zero-copy views
(``t_qpos``, ``t_qvel``, ``t_ctrl``, ``t_sensordata``, ``t_actuator_force``, ``t_qfrc_spring``, ``t_site_xpos``),
per-world model fields (``field``), ``step`` returning a mask of diverged simulations, ``reset`` / ``forward`` /
``set_const`` / ``set_joint_springs`` taking ids and values on the device, the substep program of
:mod:`legged_design.sim.drive` (``configure_drive``, ``drive_action``, ``record_substeps``, ``substep_records``,
``envelope_counts``) and the deferred buffer checks (``status``, ``check_status``). Numpy names of the same fields
serve tests and inspection.
"""

from __future__ import annotations

from typing import Any

import mujoco

from legged_design.errors import ConfigError

#: Valid values of ``sim.backend``.
BACKENDS: tuple[str, ...] = ("mujoco_batch", "warp")


def check_backend(backend: str) -> str:
    """``backend`` if it is one of :data:`BACKENDS`, else a :class:`ConfigError` listing them."""
    if backend not in BACKENDS:
        raise ConfigError(f"sim.backend={backend!r} is not a simulation backend; valid: {', '.join(BACKENDS)}")
    return backend


def make_sim(model: mujoco.MjModel, num_envs: int, sim_cfg: Any, num_threads: int = 0) -> Any:
    """The simulator of ``num_envs`` copies of ``model`` that ``sim_cfg`` (a ``SimConfig`` or its node) selects.
    ``num_threads`` sizes the mujoco_batch thread pool (``env.num_threads``)."""
    backend = check_backend(str(sim_cfg.backend))
    if backend == "mujoco_batch":
        from legged_design.sim.batch_sim import BatchSim

        return BatchSim(model, num_envs, num_threads)
    from legged_design.sim.warp_sim import WarpSim

    return WarpSim(model, num_envs, device=str(sim_cfg.device), nconmax=int(sim_cfg.nconmax),
                   njmax=int(sim_cfg.njmax))
