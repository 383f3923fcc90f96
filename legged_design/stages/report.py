"""Stage ``report``: one page per pipeline run, ``<run_dir>/report/index.html`` and its Markdown twin ``report.md``.

Assembles what the other stages wrote: one section per result file (training, checkpoint selection, walking
evaluation, roll-outs, Table I and cost maps, the optimiser comparison, maximum velocity, payload, statics, COT,
the closed-loop check, the co-design comparison), with the paper's numbers beside ours, and the run set the
evaluation stages gathered (its members and their provenance; with several design masses, the evaluation sections
once per mass: :mod:`legged_design.analysis.report.run_set`). The sections live in
:mod:`legged_design.analysis.report.sections` (a new one registers itself with
:func:`~legged_design.analysis.report.report_section`); missing parts are listed as not run. Figures are copied
into ``report/figures/`` so that the directory is self-contained.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from legged_design.analysis.report import ReportDoc, render_report
from legged_design.analysis.report.run_set import run_set_note
from legged_design.jsonio import write_text
from legged_design.paths import RunPaths
from legged_design.stages.common import stage_main


def build_report(cfg: DictConfig) -> Path:
    """Render every registered section of the run of ``cfg`` and write ``index.html`` and ``report.md``."""
    paths = RunPaths.of(cfg)
    paths.root.mkdir(parents=True, exist_ok=True)
    note = run_set_note(paths, cfg.run_set.dirs)
    if note:
        print(note)
    out = paths.report
    doc = ReportDoc(paths.root, out)
    doc.h(1, f"legged_design run '{cfg.name}'")
    doc.p(f"Preset {cfg.preset}; control type {cfg.control.type}; {cfg.env.num_envs} environments; "
          f"{cfg.train.max_iterations} training iterations; "
          f"policy at {1 / (cfg.env.sim_dt * cfg.env.decimation):.0f} Hz.")
    render_report(doc, paths)
    write_text(out / "index.html", doc.page(f"legged_design {cfg.name}"))
    write_text(out / "report.md", doc.markdown())
    print(f"[report] {out / 'index.html'}")
    return out / "index.html"


@stage_main
def main(cfg: DictConfig) -> None:
    """Assemble the run's report: ``python -m legged_design.stages.report``."""
    build_report(cfg)


if __name__ == "__main__":
    main()
