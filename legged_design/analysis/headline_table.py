"""The headline table: PEA against every no-spring variant and the unretrained base policy on the headline metrics.

From one payload result and one velocity result of the same run set and design mass
(:func:`~legged_design.analysis.payload.payload_result`, :func:`~legged_design.analysis.velocity.velocity_table`)
it gathers, seed by seed, four metrics:

- ``capacity_kg``: the payload capacity by the task definition (:mod:`legged_design.analysis.task`);
- ``capacity_falls_only_kg``: the capacity by the bound of falls alone;
- ``max_velocity@<m>``: the maximum forward velocity by the task definition at each added mass ``m`` the velocity
  protocol measures (0 kg and the design mass by default).

and compares PEA with each comparator on the same statistics: the paired difference over seeds with its Student-t
95 % interval and wins / ties / losses (:func:`~legged_design.analysis.stats.paired_difference`), the paired
bootstrap interval of the mean difference (:func:`~legged_design.analysis.stats.paired_bootstrap`) and the
probability of improvement (:func:`~legged_design.analysis.stats.probability_of_improvement`). A no-spring variant
pairs seed s with PEA's seed s. The base policy is one policy (the retraining of every seed starts from it): each
PEA seed is compared with its one value, so its intervals describe the spread of PEA's seeds only.

A capacity of ``None`` (the policy fails already at 0 kg) counts as 0 kg, in both variants alike. The statement
(:func:`headline_statement`) says in how many seeds PEA carries the design mass by the task definition and how it
compares with the strongest no-spring variant, the one chosen on the retraining runs' selection episodes
(``headline_baseline`` of the results).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from legged_design.analysis.stats import (
    paired_bootstrap,
    paired_difference,
    probability_of_improvement,
    seed_summary,
)
from legged_design.analysis.variants import PEA

#: The reference rows: policies that are not retrained per seed.
REFERENCES: tuple[str, ...] = ("base",)


def _zero_if_missing(values: Sequence[float | None]) -> list[float]:
    return [0.0 if v is None else float(v) for v in values]


def metric_values(payload: Mapping[str, Any], velocity: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Per metric its unit, the per-seed values of each variant (in the results' seed order) and each reference
    policy's one value (``references``; absent where the results have no reference row)."""
    metrics: dict[str, dict[str, Any]] = {}
    for key in ("capacity_kg", "capacity_falls_only_kg"):
        per_variant = {v: _zero_if_missing(c[key]["per_seed"]) for v, c in payload["variants"].items() if key in c}
        refs = {name: float(r[key] or 0.0) for name, r in payload.get("reference", {}).items()
                if name in REFERENCES and key in r}
        metrics[key] = {"unit": "kg", "per_variant": per_variant, "references": refs}
    variants = list(payload["variants"])  # the same run set: the same variants and seeds
    for row in velocity["table"]:
        per_variant = {v: _zero_if_missing(row[v]["per_seed"]) for v in variants if v in row}
        refs = {name: float(r["max_velocity"] or 0.0) for name, r in row.get("reference", {}).items()
                if name in REFERENCES}
        metrics[f"max_velocity@{row['added_mass']:g}"] = {"unit": "m/s", "per_variant": per_variant,
                                                           "references": refs}
    return metrics


def compare(pea: Sequence[float], other: Sequence[float], resamples: int, seed: int) -> dict[str, Any]:
    """PEA against one comparator seed by seed (``other`` has one value per PEA seed)."""
    diff = paired_difference(pea, other)
    boot = paired_bootstrap(pea, other, resamples, seed)
    return {"difference": diff["mean"], "t_ci95": diff["ci95"], "wins": diff["wins"], "ties": diff["ties"],
            "losses": diff["losses"], "bootstrap_ci95": boot["difference_ci95"], "pairs": diff["pairs"],
            "probability_of_improvement": probability_of_improvement(pea, other)}


def headline_table(payload: Mapping[str, Any], velocity: Mapping[str, Any], resamples: int,
                   seed: int) -> dict[str, Any]:
    """The table (``rows``: one per metric and comparator, the strongest no-spring variant first), the seeds and
    robots it rests on, the seeds that carry the design mass and the statement."""
    metrics = metric_values(payload, velocity)
    strongest = (payload.get("headline_baseline") or {}).get("variant")
    rows = []
    for metric, m in metrics.items():
        pea = m["per_variant"].get(PEA)
        if pea is None:
            continue
        others = sorted((v for v in m["per_variant"] if v != PEA), key=lambda v: (v != strongest, v))
        for other in others:
            values = m["per_variant"][other]
            rows.append({"metric": metric, "unit": m["unit"], "versus": other, "kind": "variant",
                         "strongest": other == strongest, "pea": seed_summary(pea), "other": seed_summary(values),
                         **compare(pea, values, resamples, seed)})
        for name, value in m["references"].items():
            rows.append({"metric": metric, "unit": m["unit"], "versus": name, "kind": "reference",
                         "strongest": False, "pea": seed_summary(pea), "other": seed_summary([value]),
                         **compare(pea, [value] * len(pea), resamples, seed)})
    design_mass = float(payload["design_mass"])
    capacities = metrics["capacity_kg"]["per_variant"].get(PEA, [])
    carried = sum(c >= design_mass - 1e-9 for c in capacities)
    record = payload.get("run_set") or {}
    return {"design_mass": design_mass, "seeds": record.get("seeds"), "strongest_no_spring": strongest,
            "robots_per_cell": {"payload": int(payload["protocol"]["num_envs"]),
                                "velocity": int(velocity["protocol"]["num_envs"])},
            "design_mass_carried": {"seeds": int(carried), "of": len(capacities)},
            "rows": rows, "statement": headline_statement(rows, design_mass, int(carried), len(capacities))}


def headline_statement(rows: Sequence[Mapping[str, Any]], design_mass: float, carried: int, of: int) -> str:
    """One sentence: the seeds in which PEA carries the design mass by the task definition, and its capacity
    against the strongest no-spring variant (difference, paired bootstrap interval, probability of
    improvement)."""
    text = f"PEA carries the design mass (+{design_mass:g} kg) by the task definition in {carried} of {of} seeds"
    head = next((r for r in rows if r["metric"] == "capacity_kg" and r["strongest"]), None)
    if head is None:
        return text + "."
    lo, hi = head["bootstrap_ci95"]
    verdict = "above zero" if lo > 0 else ("below zero" if hi < 0 else "includes zero")
    return (f"{text}; against the strongest no-spring variant ({head['versus']}, chosen on the selection episodes) "
            f"it carries {head['difference']:+.2f} kg, paired bootstrap 95 % CI [{lo:+.2f}, {hi:+.2f}] ({verdict}), "
            f"P(PEA > {head['versus']}) {head['probability_of_improvement']:.2f}, over {head['pairs']} seed pairs.")


def markdown(table: Mapping[str, Any]) -> str:
    """The table as Markdown, with what it rests on and the statement."""
    def interval(ci: Sequence[float]) -> str:
        return "–" if any(x != x for x in ci) else f"[{ci[0]:+.2f}, {ci[1]:+.2f}]"

    def mean(s: Mapping[str, Any]) -> str:
        half = s["ci95"]
        return f"{s['mean']:.2f}" + ("" if half != half else f" ± {half:.2f}")

    robots = table["robots_per_cell"]
    lines = [f"Design mass +{table['design_mass']:g} kg; seeds {table['seeds']}; {robots['payload']} robots per "
             f"payload cell, {robots['velocity']} per velocity command. Strongest no-spring variant (selection "
             f"episodes): {table['strongest_no_spring']}.", "",
             "| metric | PEA (mean ± t 95 %) | versus | its value | PEA − it | t 95 % CI | bootstrap 95 % CI | "
             "P(PEA > it) | ahead / tied / behind |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in table["rows"]:
        name = r["versus"] + (" (strongest)" if r["strongest"] else "") + (" (reference)" if r["kind"] == "reference"
                                                                          else "")
        lines.append(f"| {r['metric']} [{r['unit']}] | {mean(r['pea'])} | {name} | {mean(r['other'])} | "
                     f"{r['difference']:+.2f} | {interval(r['t_ci95'])} | {interval(r['bootstrap_ci95'])} | "
                     f"{r['probability_of_improvement']:.2f} | {r['wins']} / {r['ties']} / {r['losses']} |")
    lines += ["", table["statement"]]
    return "\n".join(lines) + "\n"
