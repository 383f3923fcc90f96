"""Which retraining variants the comparisons set against each other: PEA against every no-spring variant present,
and one of them, the headline, in the keys a single comparison has (``gain_percent``, ``pea_over_baseline``, ...).

The headline no-spring variant is chosen on the selection episodes
(:func:`legged_design.analysis.selection.headline_no_spring`) and handed in by the stage; without that choice it is
``baseline`` when present, else the first no-spring variant listed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from legged_design.config.train import NO_SPRING_VARIANTS

#: The variant with the spring.
PEA = "pea"


def no_spring_present(variants: Sequence[str]) -> list[str]:
    """The no-spring variants among ``variants``, in their order."""
    return [v for v in variants if v in NO_SPRING_VARIANTS]


def headline_variant(variants: Sequence[str], headline: str | None = None) -> str | None:
    """The no-spring variant of the headline comparison: ``headline`` when it is among ``variants``, else
    ``baseline`` when present, else the first no-spring variant; None without PEA or without a no-spring one."""
    others = no_spring_present(variants)
    if PEA not in variants or not others:
        return None
    if headline in others:
        return headline
    return "baseline" if "baseline" in others else others[0]


def headline_record(variants: Sequence[str], headline: dict[str, Any] | None) -> dict[str, Any] | None:
    """What a result names as its headline no-spring variant (``headline_baseline``): the choice ``headline`` made
    on the selection episodes when it is the one :func:`headline_variant` takes, else the default choice; None
    without a comparison."""
    head = headline_variant(variants, headline["variant"] if headline else None)
    if head is None:
        return None
    if headline and headline.get("variant") == head:
        return dict(headline)
    return {"variant": head, "basis": "default: baseline when present, else the first no-spring variant"}


#: Figure colour of each variant's runs.
COLORS = {"pea": "tab:green", "baseline": "tab:gray", "baseline_levels": "tab:blue"}


def variant_of(run_name: str) -> str:
    """The variant of a run named ``<variant>_s<seed>``."""
    return run_name.rsplit("_s", 1)[0]


def variant_color(run_name: str) -> str:
    """The figure colour of a run (:data:`COLORS`; black for a name of no variant)."""
    return COLORS.get(variant_of(run_name), "k")
