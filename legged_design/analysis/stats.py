"""Interval estimates over seeds and robots: Student-t means, paired log ratios and differences (PEA against a
no-spring variant), and beside them the paired bootstrap interval and the probability of improvement.

With three to five seeds a Student-t interval rests on the normality of the per-seed values, which capacities on
a 0.5 kg grid or maxima of 0 m/s do not have. :func:`paired_bootstrap` makes no such assumption: it resamples the
seed pairs with replacement (within strata when given) and reads the 2.5 and 97.5 % percentiles of the resampled
means. :func:`probability_of_improvement` is rliable's P(X > Y) (Agarwal et al. 2021): over every pair of a seed
of one variant and a seed of the other, the share where the first is higher, ties counting half.
"""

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


def _as_values(values: Sequence[float | None], missing_as: float) -> np.ndarray:
    return np.array([missing_as if v is None or not np.isfinite(v) else float(v) for v in values], dtype=float)


def _percentile_ci(samples: np.ndarray) -> list[float]:
    return [float(np.percentile(samples, 2.5)), float(np.percentile(samples, 97.5))]


def _resampled_means(d: np.ndarray, strata: np.ndarray, resamples: int, seed: int) -> np.ndarray:
    """Means of ``d`` over ``resamples`` draws of its entries with replacement, each stratum keeping its size."""
    rng = np.random.default_rng(seed)
    total = np.zeros(resamples)
    for label in np.unique(strata):
        members = d[strata == label]
        picks = rng.integers(0, len(members), size=(resamples, len(members)))
        total += members[picks].sum(axis=1)
    return total / len(d)


def paired_bootstrap(treatment: Sequence[float | None], control: Sequence[float | None], resamples: int, seed: int,
                     strata: Sequence[Any] | None = None, missing_as: float = 0.0) -> dict[str, Any]:
    """Paired stratified bootstrap of two variants seed by seed: percentile 95 % intervals of the mean difference
    and of the mean log ratio.

    The pairs (treatment_s, control_s) are resampled with replacement ``resamples`` times with a generator seeded
    ``seed`` (the same draws every time), within each stratum of ``strata`` (one label per pair; one stratum when
    None) so that every stratum keeps its number of pairs. The difference pairs every seed, a missing value
    counted as ``missing_as`` in both variants alike (as :func:`paired_difference`); the log ratio pairs the seeds
    where both values are finite and positive (as :func:`paired_log_ratio`), the others counted in
    ``log_ratio_excluded``. With fewer than two pairs an interval is NaN.
    """
    labels = np.array(["all"] * len(treatment) if strata is None else [str(x) for x in strata])
    t, c = _as_values(treatment, missing_as), _as_values(control, missing_as)
    d = t - c
    diff_ci = _percentile_ci(_resampled_means(d, labels, resamples, seed)) if len(d) > 1 else [float("nan")] * 2
    positive = np.array([a is not None and b is not None and np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0
                         for a, b in zip(treatment, control, strict=True)], dtype=bool)
    logs = np.log(t[positive] / c[positive]) if positive.any() else np.zeros(0)
    if len(logs) > 1:
        log_ci = _percentile_ci(_resampled_means(logs, labels[positive], resamples, seed))
    else:
        log_ci = [float("nan")] * 2
    return {"method": f"paired bootstrap over seeds, {resamples} resamples (seed {seed}), percentile interval",
            "resamples": int(resamples), "seed": int(seed), "pairs": len(d),
            "mean_difference": float(d.mean()) if len(d) else float("nan"), "difference_ci95": diff_ci,
            "log_ratio_pairs": len(logs), "log_ratio_excluded": len(d) - len(logs),
            "mean_log_ratio": float(logs.mean()) if len(logs) else float("nan"), "log_ratio_ci95": log_ci,
            "ratio_ci95": [float(np.exp(x)) for x in log_ci]}


def probability_of_improvement(treatment: Sequence[float | None], control: Sequence[float | None],
                               missing_as: float = 0.0) -> float:
    """P(treatment > control) over every pair of a treatment seed and a control seed, ties counting half
    (rliable's probability of improvement, the Mann-Whitney U statistic over the number of pairs); a missing
    value counts as ``missing_as``. NaN without values."""
    t, c = _as_values(treatment, missing_as), _as_values(control, missing_as)
    if not len(t) or not len(c):
        return float("nan")
    above = (t[:, None] > c[None, :]).mean()
    ties = (t[:, None] == c[None, :]).mean()
    return float(above + 0.5 * ties)


def pea_statistics(treatment: Sequence[float | None], control: Sequence[float | None], resamples: int, seed: int,
                   missing_as: float = 0.0) -> dict[str, Any]:
    """The comparison's keys beside the Student-t ones: ``bootstrap_ci95`` (:func:`paired_bootstrap`) and
    ``probability_of_improvement``."""
    return {"bootstrap_ci95": paired_bootstrap(treatment, control, resamples, seed, missing_as=missing_as),
            "probability_of_improvement": probability_of_improvement(treatment, control, missing_as)}


def statistics_text(c: dict[str, Any], unit: str, other: str) -> str:
    """The probability of improvement and the bootstrap intervals of one comparison of PEA with ``other``
    (:func:`pea_statistics`) in words, the difference in ``unit``."""
    b = c["bootstrap_ci95"]
    text = f"P(PEA > {other}) {c['probability_of_improvement']:.3f}"
    if b["pairs"] > 1:
        lo, hi = b["difference_ci95"]
        text += (f"; paired bootstrap ({b['resamples']} resamples of {b['pairs']} seed pairs): mean difference "
                 f"{b['mean_difference']:+.3f} {unit}, 95 % CI [{lo:+.3f}, {hi:+.3f}]")
        if b["log_ratio_pairs"] > 1:
            lo, hi = b["ratio_ci95"]
            pairs = "" if b["log_ratio_pairs"] == b["pairs"] else f" ({b['log_ratio_pairs']} pairs)"
            text += f"; ratio 95 % CI [{lo:.3f}, {hi:.3f}]{pairs}"
    return text


def difference_text(d: dict[str, Any]) -> str:
    """A paired difference (:func:`paired_difference` merged with :func:`pea_statistics`) in words: the mean with
    its Student-t and bootstrap intervals, wins / ties / losses and the probability of improvement."""
    b = d["bootstrap_ci95"]["difference_ci95"]
    return (f"{d['mean']:+.3f}, t 95 % CI [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}], bootstrap [{b[0]:+.3f}, "
            f"{b[1]:+.3f}], {d['wins']}/{d['ties']}/{d['losses']} wins/ties/losses of {d['pairs']} seeds, "
            f"P(better) {d['probability_of_improvement']:.2f}")
