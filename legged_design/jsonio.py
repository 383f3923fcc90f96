"""JSON output shared by every module: numpy, torch, paths and OmegaConf containers, written atomically."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def to_builtin(obj: Any) -> Any:
    """``json.dumps(default=...)`` hook for the types the project writes."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "tolist") and hasattr(obj, "detach"):  # torch.Tensor, without importing torch here
        return obj.detach().cpu().tolist()
    from omegaconf import DictConfig, ListConfig, OmegaConf

    if isinstance(obj, DictConfig | ListConfig):
        return OmegaConf.to_container(obj, resolve=True)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json(path: str | Path, data: Any, **dump_kwargs: Any) -> Path:
    """Write JSON atomically (a killed stage never leaves a half-written result)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=to_builtin, **dump_kwargs) + "\n")
    tmp.replace(path)
    return path
