"""Where a training iteration's time goes: a profile of it split into what a speed-up could act on.

:class:`PhaseProfiler` profiles a PPO runner's iterations with :mod:`cProfile`, the collection (policy inference
and environment steps) and the learning (returns and the PPO update) in separate profiles. :func:`time_shares`
sums a profile's own times (``tottime``: a function's time less its callees') into

- ``physics``: the batched simulator's calls (``mujoco._batch``; on warp, every function of ``warp`` and
  ``mujoco_warp``: launches and graph replays);
- ``network``: the forward arithmetic of the networks (linear layers and activations);
- ``backward``: autograd's backward pass;
- ``other``: everything else (the environment's torch and numpy code, rollout storage, the optimiser, Python).

so that the benchmark can say whether an iteration is bound by arithmetic that learning needs or by overhead that a
same-learning change could remove. The categories match function labels as :mod:`pstats` writes them
(``<built-in method torch._C._nn.linear>`` on Python 3.11, a file path and line for Python code).
"""

from __future__ import annotations

import cProfile
import pstats
from collections.abc import Callable, Iterable
from typing import Any

#: Substrings of a profiled function's label, per category (the first that matches wins).
CATEGORIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("physics", ("mujoco._batch", "/warp/", "/mujoco_warp/")),
    ("backward", ("run_backward",)),
    ("network", ("torch._C._nn.linear", "torch._C._nn.elu", "torch.relu", "torch.tanh", "torch.selu",
                 "torch._C._nn.silu", "torch._C._nn.gelu", "torch._C._nn.leaky_relu")),
)


def function_label(key: tuple[str, int, str]) -> str:
    """The label :mod:`pstats` prints for a profile key ``(file, line, name)``."""
    filename, line, name = key
    return name if filename == "~" else f"{filename}:{line}({name})"


def category_of(label: str) -> str:
    """The category (:data:`CATEGORIES`) of a function label; ``other`` when none matches."""
    for category, needles in CATEGORIES:
        if any(n in label for n in needles):
            return category
    return "other"


def time_shares(entries: Iterable[tuple[str, float]], top: int = 8) -> dict[str, Any]:
    """Seconds per category of ``(label, own seconds)`` entries, their share of the total, and the ``top``
    entries by own time."""
    entries = sorted(entries, key=lambda e: -e[1])
    seconds = {c: 0.0 for c, _ in CATEGORIES} | {"other": 0.0}
    for label, t in entries:
        seconds[category_of(label)] += t
    total = sum(seconds.values())
    return {"total_s": total, "seconds": seconds,
            "shares": {c: (s / total if total > 0 else 0.0) for c, s in seconds.items()},
            "top": [{"function": label, "seconds": t, "category": category_of(label)} for label, t in entries[:top]]}


def profile_entries(profile: cProfile.Profile) -> list[tuple[str, float]]:
    """``(label, own seconds)`` of every function a profile saw."""
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]
    return [(function_label(key), float(row[2])) for key, row in stats.items()]


class PhaseProfiler:
    """Profiles the collection and the learning of a runner's iterations apart.

    ``wrap(update)`` returns the update function to install on the algorithm: while it runs, the collection's
    profile is off and the learning's on. ``start()`` and ``stop()`` bracket the iterations profiled."""

    def __init__(self) -> None:
        self.collection = cProfile.Profile()
        self.learning = cProfile.Profile()

    def wrap(self, update: Callable[..., Any]) -> Callable[..., Any]:
        def profiled_update(*args: Any, **kwargs: Any) -> Any:
            self.collection.disable()
            self.learning.enable()
            try:
                return update(*args, **kwargs)
            finally:
                self.learning.disable()
                self.collection.enable()

        return profiled_update

    def start(self) -> None:
        self.collection.enable()

    def stop(self) -> None:
        self.collection.disable()

    def shares(self, top: int = 8) -> dict[str, dict[str, Any]]:
        return {"collection": time_shares(profile_entries(self.collection), top),
                "learning": time_shares(profile_entries(self.learning), top)}
