"""Where the robot's quantities live in MuJoCo's arrays, and the robot state read from the simulation's views.

:class:`ModelIndex` resolves names once (joints, base, sensors, feet). :class:`StateReader` turns the
simulation's state and derived fields (torch views on its device) into the float32 tensors the observation,
reward and termination terms read, on the same device:

- base position and orientation (quaternion w, x, y, z), base linear velocity in the body frame (MuJoCo's free
  joint gives it in the world frame: rotated by the inverse base orientation), base angular velocity (MuJoCo:
  body frame already), gravity projected into the body frame;
- joint angles and speeds, the motor torque (``actuator_force``) and the spring torque (``qfrc_spring``) of the
  last substep's start;
- foot contact forces and velocities (sensors), a foot in contact when its normal force exceeds 1 N, and the
  contact flags of the termination and penalised bodies.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from legged_design.envs.quaternion import rotate_inverse
from legged_design.robots.description import RobotDescription


@dataclass(frozen=True)
class ModelIndex:
    """Ids and addresses of the robot's joints, base, sensors and feet in the compiled model."""

    joint_ids: np.ndarray
    qpos_adr: np.ndarray
    qvel_adr: np.ndarray
    base_id: int
    base_qpos: int
    base_qvel: int
    foot_force_idx: list[int]
    """Sensor data entries of the feet's contact forces, (fx, fy, fz) per foot."""
    foot_vel_idx: list[int]
    term_idx: list[int]
    """Contact-found entries of the termination sensors."""
    pen_idx: list[int]
    """Contact-found entries of the penalised sensors."""
    foot_site_ids: np.ndarray
    foot_radius: float

    @classmethod
    def of(cls, model: mujoco.MjModel, robot: RobotDescription) -> ModelIndex:
        def obj_id(kind: mujoco.mjtObj, name: str) -> int:
            return mujoco.mj_name2id(model, kind, name)

        joint_ids = np.array([obj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names])
        base_id = obj_id(mujoco.mjtObj.mjOBJ_BODY, robot.base_body)
        if model.jnt_type[model.body_jntadr[base_id]] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"base body {robot.base_body} must have a free joint")

        def sensor_slice(name: str) -> list[int]:
            sid = obj_id(mujoco.mjtObj.mjOBJ_SENSOR, name)
            adr, dim = int(model.sensor_adr[sid]), int(model.sensor_dim[sid])
            return list(range(adr, adr + dim))

        foot_site_ids = np.array([obj_id(mujoco.mjtObj.mjOBJ_SITE, s) for s in robot.foot_sites])
        foot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in model.site_bodyid[foot_site_ids]
                      and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
        return cls(
            joint_ids=joint_ids,
            qpos_adr=model.jnt_qposadr[joint_ids],
            qvel_adr=model.jnt_dofadr[joint_ids],
            base_id=base_id,
            base_qpos=int(model.jnt_qposadr[model.body_jntadr[base_id]]),
            base_qvel=int(model.jnt_dofadr[model.body_jntadr[base_id]]),
            # foot contact sensors are [found, fx, fy, fz]: keep the force
            foot_force_idx=[i for s in robot.foot_sensors for i in sensor_slice(s)[1:4]],
            foot_vel_idx=[i for s in robot.foot_velocity_sensors for i in sensor_slice(s)],
            term_idx=[sensor_slice(s)[0] for s in robot.termination_sensors],
            pen_idx=[sensor_slice(s)[0] for s in robot.penalised_sensors],
            foot_site_ids=foot_site_ids,
            foot_radius=float(model.geom_size[foot_geoms[0], 0]) if foot_geoms else 0.0,
        )


#: Normal force [N] above which a foot counts as in contact.
CONTACT_FORCE = 1.0

#: Names of the state tensors :meth:`StateReader.read` returns.
STATE_NAMES: tuple[str, ...] = (
    "base_pos", "base_quat", "base_lin_vel", "base_ang_vel", "projected_gravity", "joint_pos", "joint_vel",
    "motor_torque", "spring_torque", "foot_force", "foot_vel", "foot_contact", "termination_contact",
    "penalised_contact",
)


class StateReader:
    """Reads the robot state from a simulation's torch views (see the module docstring), on ``device``."""

    def __init__(self, index: ModelIndex, num_envs: int, device: torch.device) -> None:
        def on_device(values: object) -> torch.Tensor:
            return torch.as_tensor(values, dtype=torch.long, device=device)

        self.index = index
        self.qpos_adr = on_device(index.qpos_adr)
        self.qvel_adr = on_device(index.qvel_adr)
        self.foot_force_idx = on_device(index.foot_force_idx)
        self.foot_vel_idx = on_device(index.foot_vel_idx)
        self.term_idx = on_device(index.term_idx)
        self.pen_idx = on_device(index.pen_idx)
        self.gravity = torch.tensor([[0.0, 0.0, -1.0]], device=device).expand(num_envs, 3)

    def read(self, sim: object, ids: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """The state of every robot, or of robots ``ids`` (device ids), as fresh float32 tensors."""
        qpos, qvel, sd = sim.t_qpos, sim.t_qvel, sim.t_sensordata
        force, spring = sim.t_actuator_force, sim.t_qfrc_spring
        if ids is not None:
            qpos, qvel, sd, force, spring = qpos[ids], qvel[ids], sd[ids], force[ids], spring[ids]
        # one float32 copy per source array (a copy also where the simulation is float32 already: its buffers
        # change under later calls, e.g. a forward pass for other robots' resets); everything below slices them
        qpos, qvel, sdf = (x.to(torch.float32, copy=True) for x in (qpos, qvel, sd))
        n = qpos.shape[0]
        b, v = self.index.base_qpos, self.index.base_qvel
        base_quat = qpos[:, b + 3 : b + 7]
        foot_force = sdf[:, self.foot_force_idx].view(n, -1, 3)
        return {
            "base_pos": qpos[:, b : b + 3],
            "base_quat": base_quat,
            "base_lin_vel": rotate_inverse(base_quat, qvel[:, v : v + 3]),
            "base_ang_vel": qvel[:, v + 3 : v + 6],  # MuJoCo: body frame already
            "projected_gravity": rotate_inverse(base_quat, self.gravity[:n]),
            "joint_pos": qpos[:, self.qpos_adr],
            "joint_vel": qvel[:, self.qvel_adr],
            "motor_torque": force.to(torch.float32, copy=True),
            "spring_torque": spring[:, self.qvel_adr].float(),  # indexing copies
            "foot_force": foot_force,
            "foot_vel": sdf[:, self.foot_vel_idx].view(n, -1, 3),
            "foot_contact": foot_force[:, :, 2].abs() > CONTACT_FORCE,
            "termination_contact": (sdf[:, self.term_idx] > 0).any(dim=1),
            "penalised_contact": sdf[:, self.pen_idx] > 0,
        }
