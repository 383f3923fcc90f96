"""Interval estimates over seeds and robots: Student-t means and paired log ratios (PEA against baseline)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def mean_ci95(x: np.ndarray) -> tuple[float, float, int]:
    """Mean and half-width of the Student-t 95 % confidence interval, ignoring NaN (with 3 seeds the t factor is
    4.30, not the normal 1.96)."""
    from scipy.stats import t as student_t

    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return float("nan"), float("nan"), 0
    if len(x) == 1:
        return float(x[0]), float("nan"), 1
    half = student_t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return float(x.mean()), float(half), len(x)


def seed_summary(values: Sequence[float | None]) -> dict[str, Any]:
    """Mean and Student-t 95 % half-width over seeds (``None``: no value for that seed, left out), with the
    per-seed values as given."""
    mean, ci, n = mean_ci95(np.array([np.nan if v is None else v for v in values], dtype=float))
    return {"mean": mean, "ci95": ci, "seeds": n, "per_seed": list(values)}


def paired_log_ratio(treatment: Sequence[float | None], control: Sequence[float | None]) -> dict[str, Any]:
    """Paired comparison of two variants seed by seed on the log scale.

    For every seed s with both values finite and positive, d_s = ln(treatment_s / control_s); the mean of d with
    its Student-t 95 % interval is mapped back to a ratio (``ratio``, ``ratio_ci95`` = [low, high]) and to a gain
    in percent. Log ratios make a doubling and a halving symmetric and let seeds of different difficulty pair up;
    seeds where either value is zero or missing cannot enter a ratio and are counted in ``excluded``.
    """
    pairs = [(float(t), float(c)) for t, c in zip(treatment, control, strict=True)
             if t is not None and c is not None and np.isfinite(t) and np.isfinite(c) and t > 0 and c > 0]
    d = np.log(np.array([t / c for t, c in pairs], dtype=float))
    mean, half, n = mean_ci95(d)
    ratio = float(np.exp(mean)) if n else float("nan")
    low, high = (float(np.exp(mean - half)), float(np.exp(mean + half))) if n > 1 else (float("nan"), float("nan"))
    return {"method": "paired Student t on ln(treatment / control) over seeds", "pairs": n,
            "excluded": len(treatment) - n, "ratio": ratio, "ratio_ci95": [low, high],
            "gain_percent": 100.0 * (ratio - 1.0), "gain_percent_ci95": [100.0 * (low - 1.0), 100.0 * (high - 1.0)],
            "per_seed_log_ratio": [float(x) for x in d]}


def paired_difference(treatment: Sequence[float | None], control: Sequence[float | None],
                      missing_as: float = 0.0) -> dict[str, Any]:
    """Paired comparison of two variants seed by seed on the difference ``treatment_s - control_s``.

    Unlike :func:`paired_log_ratio` every seed pairs up: a missing value (``None``, e.g. a policy that fails
    already at the lightest payload) counts as ``missing_as`` in both variants alike, so a seed where only the
    baseline fails is not dropped in the treatment's favour, nor one where only the treatment fails in its
    disfavour. Mean with its Student-t 95 % interval, and ``wins`` / ``ties`` / ``losses`` of the treatment.
    """
    def value(v: float | None) -> float:
        return missing_as if v is None or not np.isfinite(v) else float(v)

    d = np.array([value(t) - value(c) for t, c in zip(treatment, control, strict=True)], dtype=float)
    mean, half, n = mean_ci95(d)
    ci = [mean - half, mean + half] if n > 1 else [float("nan"), float("nan")]
    return {"method": f"paired Student t on treatment - control over seeds, missing values counted as {missing_as:g}",
            "pairs": n, "mean": mean, "ci95": ci, "per_seed": [float(x) for x in d],
            "wins": int((d > 0).sum()), "ties": int((d == 0).sum()), "losses": int((d < 0).sum())}
