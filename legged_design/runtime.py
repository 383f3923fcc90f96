"""Process-wide settings every stage and sweep shares: seeding the generators and torch's thread count."""

from __future__ import annotations

import random

import numpy as np
import torch


def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's legacy global and torch's generators (a training run is reproducible from ``seed``)."""
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 - seeds the legacy global RNG that third-party code may use
    torch.manual_seed(seed)


def set_torch_threads(n: int) -> None:
    """Torch's intra-op threads; 0 keeps torch's default (every core)."""
    if n > 0:
        torch.set_num_threads(n)
