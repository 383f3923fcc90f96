"""Stage ``headline-table`` (``make headline-table``): PEA against every no-spring variant and the base policy on
the headline metrics, in one table.

It reads the payload and velocity results of the run set (``eval/payload.json`` and ``eval/velocity.json``, per
design mass in ``by_design_mass/mass_<m>/eval/`` when the set spans several; the payload and velocity stages write
them) and writes ``headline_table.json`` and ``headline_table.md`` beside them. The metrics and statistics are in
:mod:`legged_design.analysis.headline_table`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.headline_table import headline_table, markdown
from legged_design.analysis.run_set import RunGroup, gather_run_set
from legged_design.errors import InputError
from legged_design.jsonio import write_text
from legged_design.stages.common import stage_main


class MissingResultError(InputError, FileNotFoundError):
    """The payload or velocity result the table reads has not been written."""


def _read(path: Path, stage: str) -> dict[str, Any]:
    if not path.is_file():
        raise MissingResultError(f"{path} does not exist; run the {stage} stage first (make {stage})")
    return json.loads(path.read_text())


def tabulate_headline(cfg: DictConfig) -> dict[str, Any]:
    """Build, write and print the table of every design mass of the run set; the result
    (``{"by_design_mass": ...}`` for a set of several design masses)."""
    run_set = gather_run_set(cfg)
    resamples, seed = int(cfg.stats.bootstrap_resamples), int(cfg.stats.bootstrap_seed)

    def evaluate(group: RunGroup, out: Path) -> tuple[dict[str, Any], list[str]]:
        table = headline_table(_read(out / "payload.json", "payload"), _read(out / "velocity.json", "velocity"),
                               resamples, seed)
        text = markdown(table)
        write_text(out / "headline_table.md", text)
        return table, text.rstrip("\n").splitlines()

    return run_set.evaluate("headline_table", evaluate)


@stage_main
def main(cfg: DictConfig) -> None:
    """The headline table: ``python -m legged_design.stages.headline_table``."""
    tabulate_headline(cfg)


if __name__ == "__main__":
    main()
