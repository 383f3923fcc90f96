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
