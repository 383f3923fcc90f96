"""Offscreen video of one environment (``mujoco.Renderer``; MUJOCO_GL=egl by default) written as MP4."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import imageio_ffmpeg
import mujoco
import torch

from legged_design.envs.legged_env import LeggedEnv


def record_video(env: LeggedEnv, policy: Any, path: Path, seconds: float, command: list[float],
                 fps: int = 30, size: tuple[int, int] = (640, 360), camera: str = "track") -> Path:
    """Run the policy on every environment and film environment 0 for ``seconds``."""
    env.set_fixed_command(list(command))
    obs = env.reset_all()
    model = env.sim.get_model(0)
    width, height = size
    renderer = mujoco.Renderer(model, height=height, width=width)
    every = max(1, round(1.0 / (fps * env.dt)))
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(str(path), size, fps=round(1.0 / (every * env.dt)), quality=7,
                                         macro_block_size=8)
    writer.send(None)
    data = None
    try:
        with torch.inference_mode():
            for step in range(round(seconds / env.dt)):
                obs, *_ = env.step(policy(obs))
                if step % every == 0:
                    data = env.sim.get_data(0, data)
                    renderer.update_scene(data, camera=camera)
                    writer.send(renderer.render().tobytes())
    finally:
        writer.close()
        renderer.close()
    return path
