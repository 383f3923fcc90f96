"""``make report-check``: the tiny pipeline's report renders in headless Chromium (slow), and the checks on the
screenshot tell a blank page from a real one (fast)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg

from legged_design.analysis import browser
from legged_design.analysis.browser import (
    WINDOW,
    ChromiumNotFound,
    RenderError,
    ReportMissing,
    check_not_blank,
    check_report,
    content_fraction,
    ensure_chromium,
    image_size,
)


def _png(path: Path, pixels: np.ndarray) -> Path:
    mpimg.imsave(path, pixels)
    return path


def test_blank_check_fails_a_white_page_and_passes_one_with_content(tmp_path):
    white = np.ones((300, 120, 3))
    blank = _png(tmp_path / "white.png", white)
    assert content_fraction(blank) == 0.0
    with pytest.raises(RenderError, match="looks blank"):
        check_not_blank(blank)
    page = white.copy()
    page[20:40, 10:110] = 0.13  # a heading
    page[60:200:6, 10:100] = 0.3  # lines of text
    page[220:290, 10:110] = [0.2, 0.4, 0.8]  # a figure
    drawn = _png(tmp_path / "page.png", page)
    assert 0.1 < check_not_blank(drawn) < 0.5
    assert image_size(drawn) == (120, 300)
    almost_white = white.copy()
    almost_white[::50, ::50] = 0.0  # a few stray pixels are not a page
    with pytest.raises(RenderError):
        check_not_blank(_png(tmp_path / "specks.png", almost_white))
    grey = _png(tmp_path / "grey.png", np.full((300, 120, 3), 0.5))  # blank in another colour is blank too
    with pytest.raises(RenderError):
        check_not_blank(grey)


def test_missing_report_and_missing_chromium_say_what_to_do(tmp_path, monkeypatch):
    with pytest.raises(ReportMissing, match=r"run `make report NAME=x` first"):
        check_report(tmp_path / "runs/x/report/index.html")
    monkeypatch.delenv("CHROMIUM", raising=False)
    monkeypatch.setattr(browser.shutil, "which", lambda name: None)  # neither chromium nor apt-get
    with pytest.raises(ChromiumNotFound, match=r"^report-check needs Chromium: apt-get install chromium"):
        ensure_chromium()


@pytest.mark.slow
def test_tiny_pipeline_report_renders_in_headless_chromium(make_cfg):
    try:
        ensure_chromium()
    except ChromiumNotFound as err:
        pytest.skip(str(err))
    from legged_design.stages.pipeline import run_pipeline

    cfg = make_cfg("design.masses=[3.0]", "rollout.masses=[0.0,3.0]", "retrain.design_mass=3.0")
    run_pipeline(cfg)
    html = Path(cfg.run_dir) / "report" / "index.html"
    png, frac = check_report(html)
    assert png == html.with_name("screenshot.png").resolve() and png.stat().st_size > 0
    assert image_size(png) == WINDOW
    assert frac >= browser.MIN_CONTENT


# ---------------------------------------------------------------------------------------------- section registry
def _registry(monkeypatch):
    """The section registry with the built-in sections, restored after the test."""
    from legged_design.analysis.report import registry

    monkeypatch.setattr(registry, "SECTIONS", list(registry.SECTIONS))
    return registry


def _render(run: Path, sections=None) -> str:
    from legged_design.analysis.report import ReportDoc, render_sections
    from legged_design.paths import RunPaths

    doc = ReportDoc(run, run / "report")
    render_sections(doc, RunPaths(run), sections)
    return doc.markdown()


def test_a_registered_section_appears_when_its_file_exists_and_is_skipped_or_noted_when_missing(tmp_path,
                                                                                                monkeypatch):
    registry = _registry(monkeypatch)
    seen = []

    @registry.report_section("eval", "jump.json", order=55, heading=(2, "Jump height"))
    def jump(ctx) -> None:
        seen.append(ctx.files)
        ctx.doc.p(f"jumps {ctx.data['height_m']} m")

    @registry.report_section("eval", "hop.json", order=56, heading=(2, "Hop"), missing=("hopping", "make hop"))
    def hop(ctx) -> None:
        ctx.doc.p("hops")

    run = tmp_path / "run"
    text = _render(run)
    assert "Jump height" not in text and not seen  # no file, no note: skipped
    assert "## Hop\n\nNot run yet: hopping (`make hop`)." in text  # no file, a note: heading and note
    (run / "eval").mkdir(parents=True)
    (run / "eval" / "jump.json").write_text('{"height_m": 0.25}')
    (run / "eval" / "hop.json").write_text("{}")  # empty: nothing to show
    text = _render(run)
    assert "## Jump height\n\njumps 0.25 m" in text and seen == [[run / "eval" / "jump.json"]]
    assert "Not run yet: hopping" in text
    # sections come in their order: the jump (55) after the COT (50) and before the closed-loop check (60)
    assert text.index("Cost of transport") < text.index("Jump height") < text.index("Closed-loop design check")


def test_a_new_section_reaches_the_report_without_editing_build_report(make_cfg, monkeypatch):
    from legged_design.stages.report import build_report

    registry = _registry(monkeypatch)

    @registry.report_section("root", "jumps/*.json", order=99, heading=(2, "Jumps"))
    def jumps(ctx) -> None:
        ctx.doc.table(["file"], [[p.name] for p in ctx.files])

    cfg = make_cfg()
    run = Path(cfg.run_dir)
    assert "Jumps" not in (build_report(cfg).parent / "report.md").read_text()
    (run / "jumps").mkdir(parents=True)
    for name in ("b.json", "a.json"):
        (run / "jumps" / name).write_text("{}")
    index = build_report(cfg)
    text = (index.parent / "report.md").read_text()
    assert "## Jumps\n\n| file |\n|---|\n| a.json |\n| b.json |" in text
    assert "<h2>Jumps</h2>" in index.read_text()
    # registering again under the same name replaces the section, it does not add a second one
    registry.report_section("root", "jumps/*.json", order=99, heading=(2, "Jumps"))(jumps)
    assert sum(s.name.endswith(".jumps") for s in registry.SECTIONS) == 1


def test_a_section_must_name_a_run_directory(monkeypatch):
    registry = _registry(monkeypatch)
    with pytest.raises(ValueError, match="RunPaths has no directory 'evals'"):
        registry.report_section("evals", "x.json", order=1)


def test_the_velocity_and_codesign_sections_show_their_files(tmp_path):
    import json

    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    nan = float("nan")
    (run / "eval" / "velocity.json").write_text(json.dumps({
        "table": [{"added_mass": 0.0, "baseline": {"max_velocity_mean": 1.0, "ci95": 0.1, "seeds": 2},
                   "pea": {"max_velocity_mean": 1.25, "ci95": nan, "seeds": 2, "censored_seeds": 2},
                   "gain_percent": 25.0, "gain_percent_paired": {"mean": 24.0, "ci95": 3.0}}],
        "protocol": {"v_max": 0.4}, "paper": {"baseline_m_s": 2.5, "pea_m_s": 3.5, "gain_percent": 40.0}}))
    text = _render(run)
    assert "| 0 | 1 | 0.1 | 2 | 1.25 | – | 2 | 25 | 24 | 3 |" in text
    assert "Warning: 2 policy sweeps still walked at the top command 0.4 m/s" in text
    assert "Paper: 2.5 → 3.5 m/s (+40.0 %)" in text
    assert "Method comparison" not in text  # the co-design comparison is optional: no note when absent
    (run / "codesign").mkdir()
    (run / "codesign" / "compare.json").write_text(json.dumps({
        "design_mass": 1.5, "eval_seeds": [100, 101],
        "methods": {"replay": {"closed_loop_J": {"mean": 2.0, "ci95": 0.5, "seeds": 2},
                               "payload_capacity_kg": {"mean": 1.0, "ci95": 0.25}, "evaluations": 20, "wall_s": 9.0},
                    "closed_loop": {"closed_loop_J": {"mean": 1.5, "ci95": 0.5, "seeds": 2},
                                    "payload_capacity_kg": {"mean": 1.25, "ci95": 0.25},
                                    "payload_capacity_falls_only_kg": {"mean": 2.5},
                                    "max_velocity": {"0.0": {"mean": 1.2}, "1.5": {"mean": 0.5}},
                                    "evaluations": 20, "wall_s": 90.0,
                                    "versus_replay": {"J_ratio_paired": {"ratio": 0.75},
                                                      "capacity_minus_replay_kg": {
                                                          "mean": 0.25, "ci95": [-0.5, 1.0], "pairs": 2, "wins": 1,
                                                          "ties": 1, "losses": 0, "probability_of_improvement": 0.75,
                                                          "bootstrap_ci95": {"difference_ci95": [0.0, 0.5]}}}}}}))
    text = _render(run)
    assert "## 7. Method comparison (co-design)" in text and "+1.5 kg on the held-out seeds [100, 101]" in text
    assert "| replay | 2 | 0.5 | 2 | 1 | 0.25 | – |  | – | 20 | 9 |" in text
    assert "| closed_loop | 1.5 | 0.5 | 2 | 1.25 | 0.25 | 2.5 | +0 kg 1.20; +1.5 kg 0.50 | 0.75 | 20 | 90 |" in text
    assert ("closed_loop − replay, capacity (task) [kg]: +0.250, t 95 % CI [-0.500, +1.000], bootstrap [+0.000, "
            "+0.500], 1/1/0 wins/ties/losses of 2 seeds, P(better) 0.75.") in text


def test_the_sections_show_the_task_and_falls_only_figures_and_pea_against_each_no_spring_variant(tmp_path):
    import json

    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    boot = {"pairs": 2, "mean_difference": 0.3, "difference_ci95": [0.2, 0.4], "log_ratio_pairs": 2,
            "ratio_ci95": [1.25, 1.5]}
    versus = {"gain_percent": 40.0, "log_ratio_paired": {"ratio_ci95": [1.1, 1.7]}, "bootstrap_ci95": boot,
              "probability_of_improvement": 1.0}
    variant = {"max_velocity_mean": 0.75, "ci95": 0.1, "seeds": 2, "falls_only": {"max_velocity_mean": 1.0}}
    (run / "eval" / "velocity.json").write_text(json.dumps({
        "table": [{"added_mass": 0.0, "baseline": {**variant, "max_velocity_mean": 1.0},
                   "baseline_levels": variant,
                   "pea": {**variant, "max_velocity_mean": 1.05, "censored_by_curriculum_seeds": 1},
                   "gain_percent": 40.0, "gain_percent_paired": {"mean": 41.0, "ci95": 3.0},
                   "headline_baseline": "baseline_levels",
                   "versus": {"baseline_levels": versus}}],
        "headline_baseline": {"variant": "baseline_levels", "basis": "selection episodes"},
        "protocol": {"v_max": 0.4}, "paper": {"baseline_m_s": 2.5, "pea_m_s": 3.5, "gain_percent": 40.0}}))
    summary = {"mean": 1.0, "ci95": 0.5, "seeds": 2}
    (run / "eval" / "payload.json").write_text(json.dumps({
        "protocol": {"commands": ["stand"], "required": ["stand"], "max_fall_rate": 0.05, "num_envs": 20},
        "design_mass": 1.5,
        "variants": {"pea": {"capacity_kg": summary, "capacity_falls_only_kg": {"mean": 2.0},
                             "per_command": {"stand": {"capacity_kg": summary,
                                                       "capacity_falls_only_kg": {"mean": 2.5}}}}},
        "versus": {"baseline": {"pea_minus_baseline_kg": {"mean": 0.5, "ci95": [0.25, 0.75]},
                                "pea_over_baseline": {"ratio_ci95": [1.5, 2.5]}, "bootstrap_ci95": boot,
                                "probability_of_improvement": 0.875}},
        "headline_baseline": {"variant": "baseline", "basis": "default: baseline when present"}}))
    text = _render(run)
    assert "| mass [kg] | baseline [m/s] | ± 95 % | seeds | baseline_levels [m/s] | ± 95 % | seeds | PEA [m/s] |" \
        in text
    assert "| 0 | 1 | 0.75 | 1.05 | 1 | 1 | 1 |" in text  # task: baseline, levels, PEA; falls only: 1, 1, 1
    assert ("| 0 | baseline_levels | gain 40.0 %, ratio [1.1, 1.7] | 0.3 | [0.2, 0.4] | [1.25, 1.5] | 1 |"
            in text)
    assert "Headline comparison (the figures above) against baseline_levels: selection episodes." in text
    assert "in 1 policy sweeps the command that ends the maximum (the first failing one) lies above the top" in text
    assert "| pea | 1 | 0.5 | 2 | 2 | 1 | 2.5 |" in text  # capacity, falls only, per command and its falls only
    assert "| overall | baseline | +0.50 kg [0.25, 0.75], ratio [1.5, 2.5] | 0.3 | [0.2, 0.4] | [1.25, 1.5] | 0.875 |" \
        in text


def test_the_unretrained_policy_shows_as_a_reference_row_and_the_budget_curves_get_their_section(tmp_path):
    import json

    run = tmp_path / "run"
    (run / "eval").mkdir(parents=True)
    summary = {"mean": 1.0, "ci95": 0.5, "seeds": 2}
    (run / "eval" / "payload.json").write_text(json.dumps({
        "protocol": {"commands": ["stand"], "required": ["stand"], "max_fall_rate": 0.05, "num_envs": 20},
        "design_mass": 3.0,
        "variants": {"pea": {"capacity_kg": summary, "per_command": {"stand": {"capacity_kg": summary}}}},
        "reference": {"base": {"capacity_kg": None, "capacity_falls_only_kg": 0.5,
                               "per_command": {"stand": {"capacity_kg": 0.25, "capacity_falls_only_kg": 0.5}}}}}))
    (run / "eval" / "velocity.json").write_text(json.dumps({
        "table": [{"added_mass": 0.0, "pea": {"max_velocity_mean": 1.0, "ci95": 0.1, "seeds": 2},
                   "reference": {"base": {"max_velocity": 0.6, "max_velocity_falls_only": 0.8,
                                          "pea_minus_reference": {"mean": 0.4, "ci95": 0.1, "seeds": 2}}}}],
        "protocol": {"v_max": 0.4}, "paper": {"baseline_m_s": 2.5, "pea_m_s": 3.5, "gain_percent": 40.0}}))
    text = _render(run)
    assert "| base (reference) | – | – | 1 | 0.5 | 0.25 | 0.5 |" in text  # fails at 0 kg overall: no capacity
    assert "| 0 | base | 0.6 | 0.8 | 0.4 | 0.1 |" in text
    assert "Not run yet: budget curves (`make budget`)" in text
    boot = {"mean_difference": 0.5, "difference_ci95": [0.25, 0.75]}
    row = {"iterations": 51, "pea": {"mean": 1.5}, "baseline": {"mean": 1.0},
           "versus": {"baseline": {"bootstrap_ci95": boot, "probability_of_improvement": 0.75}}}
    (run / "eval" / "budget.json").write_text(json.dumps({
        "every": 50, "seeds": [0, 1], "variants": ["pea", "baseline"],
        "robots_per_cell": {"payload": 20, "velocity": 20}, "metrics": {"capacity_kg": {"unit": "kg", "rows": [row]}},
        "statements": ["capacity_kg: PEA minus baseline ... the gap held"]}))
    text = _render(run)
    assert "| capacity_kg | 51 | 1.5 | 1 | baseline | 0.5 | [0.25, 0.75] | 0.75 |" in text
    assert "Every 50th checkpoint and the last of each retraining run, 2 seeds per variant (pea, baseline)" in text
    assert "the gap held" in text
