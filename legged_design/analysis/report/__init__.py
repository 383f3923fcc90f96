"""The run report: its document builder (:mod:`.document`), the section registry (:mod:`.registry`) and the
sections of the pipeline's result files (:mod:`.sections`, registered on import of this package) and of a run set
(:mod:`.run_set`: its members, and the evaluation sections per design mass)."""

import legged_design.analysis.report.sections  # noqa: F401 - registers the built-in sections
from legged_design.analysis.report.document import ReportDoc
from legged_design.analysis.report.registry import (
    SECTIONS,
    Section,
    SectionContext,
    render_sections,
    report_section,
)
from legged_design.analysis.report.run_set import render_report  # registers the run set's section

__all__ = ["SECTIONS", "ReportDoc", "Section", "SectionContext", "render_report", "render_sections", "report_section"]
