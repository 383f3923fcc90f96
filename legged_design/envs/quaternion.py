"""Quaternion helpers on batches, MuJoCo convention: (w, x, y, z)."""

from __future__ import annotations

import torch


def rotate_inverse(quat: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """Express world-frame vectors ``vec`` (N, 3) in the body frame of unit quaternions ``quat`` (N, 4)."""
    w = quat[:, :1]
    u = quat[:, 1:]
    t = 2.0 * torch.linalg.cross(u, vec, dim=-1)
    return vec - w * t + torch.linalg.cross(u, t, dim=-1)


def rotate(quat: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """Express body-frame vectors ``vec`` (N, 3) in the world frame."""
    w = quat[:, :1]
    u = quat[:, 1:]
    t = 2.0 * torch.linalg.cross(u, vec, dim=-1)
    return vec + w * t + torch.linalg.cross(u, t, dim=-1)


def yaw(quat: torch.Tensor) -> torch.Tensor:
    """Heading angle of the body x axis in the world x-y plane (N,)."""
    w, x, y, z = quat.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def from_yaw(angle: torch.Tensor) -> torch.Tensor:
    """Quaternions of a pure rotation about world z (N, 4)."""
    half = 0.5 * angle
    zeros = torch.zeros_like(half)
    return torch.stack([torch.cos(half), zeros, zeros, torch.sin(half)], dim=-1)


def wrap_to_pi(angle: torch.Tensor) -> torch.Tensor:
    return torch.remainder(angle + torch.pi, 2.0 * torch.pi) - torch.pi
