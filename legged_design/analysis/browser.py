"""Render a report page in headless Chromium and check that the screenshot shows something (``make report-check``).

``ensure_chromium()`` finds the ``chromium`` binary (``$CHROMIUM`` overrides it) and, when it is missing and the
user is root with ``apt-get`` available, installs Debian's ``chromium`` package. ``render_screenshot()`` renders a
page with the flags this closed network needs (no network services, no GPU, a fresh profile).
``content_fraction()`` / ``check_not_blank()`` tell a real page from a blank one.

Command line: ``python -m legged_design.analysis.browser runs/<name>/report/index.html [--out PNG]``; the
screenshot defaults to ``screenshot.png`` beside the page. Each failure prints one line and exits non-zero.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from legged_design.errors import InputError

WINDOW = (1200, 3000)  # width, height of the screenshot in pixels
INSTALL_HINT = "report-check needs Chromium: apt-get install chromium (as root)"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")
MIN_CONTENT = 0.01  # share of pixels that must differ from the background colour
COLOUR_TOL = 16 / 255  # a pixel differs from the background when a channel is off by more than this


class ChromiumNotFound(InputError, FileNotFoundError):
    """No Chromium binary, and it could not be installed here."""


class ReportMissing(InputError, FileNotFoundError):
    """The page to render does not exist."""


class RenderError(RuntimeError):
    """Chromium ran but wrote no usable screenshot, or the screenshot is blank."""


def find_chromium() -> str | None:
    override = os.environ.get("CHROMIUM")
    return shutil.which(override) if override else shutil.which("chromium")


def ensure_chromium(install: bool = True) -> str:
    """Path of the Chromium binary, installing Debian's ``chromium`` when root with apt; else ChromiumNotFound."""
    found = find_chromium()
    if found:
        return found
    can_install = install and not os.environ.get("CHROMIUM") and os.geteuid() == 0 and shutil.which("apt-get")
    if not can_install:
        raise ChromiumNotFound(INSTALL_HINT)
    print("installing Chromium (apt-get install chromium) ...", file=sys.stderr, flush=True)
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "update", "-qq"],
                ["apt-get", "install", "-y", "-qq", "--no-install-recommends", "chromium"]):
        out = subprocess.run(cmd, env=env, capture_output=True, text=True)
        if out.returncode != 0:
            last = (out.stderr or out.stdout).strip().splitlines()[-1:] or [f"exit status {out.returncode}"]
            raise ChromiumNotFound(f"{INSTALL_HINT}; `{' '.join(cmd)}` failed here: {last[0]}")
    found = find_chromium()
    if not found:
        raise ChromiumNotFound(f"{INSTALL_HINT}; the package installed but `chromium` is not on PATH")
    return found


def render_screenshot(html: Path, png: Path, window: tuple[int, int] = WINDOW, timeout: float = 180.0,
                      chromium: str | None = None) -> Path:
    """Screenshot ``html`` (a local file) into ``png`` at ``window`` = (width, height) pixels."""
    html, png = Path(html).resolve(), Path(png).resolve()
    if not html.is_file():
        name = f" NAME={html.parent.parent.name}" if html.parent.name == "report" else ""
        raise ReportMissing(f"no report at {html}: run `make report{name}` first")
    chromium = chromium or ensure_chromium()
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="report-check-") as profile:
        cmd = [chromium, *FLAGS, f"--user-data-dir={profile}", f"--window-size={window[0]},{window[1]}",
               f"--screenshot={png}", html.as_uri()]
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired as err:
            raise RenderError(f"chromium did not finish within {timeout:.0f} s rendering {html}") from err
    if out.returncode != 0 or not png.is_file():
        tail = " | ".join(out.stderr.strip().splitlines()[-3:])
        raise RenderError(f"chromium (exit status {out.returncode}) wrote no screenshot of {html}: {tail}")
    return png


def load_rgb(png: Path) -> np.ndarray:
    """Pixels as an (H, W, 3) float array in [0, 1] (alpha dropped, grey expanded)."""
    from matplotlib import image as mpimg

    img = np.asarray(mpimg.imread(str(png)), dtype=np.float64)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    img = img[..., :3]
    return img / 255.0 if img.max() > 1.0 else img


def content_fraction(png: Path) -> float:
    """Share of pixels whose colour differs from the background (the most common colour)."""
    img = load_rgb(png)
    q = np.round(img * 255).astype(np.int64)
    packed = (q[..., 0] << 16 | q[..., 1] << 8 | q[..., 2]).ravel()
    values, counts = np.unique(packed, return_counts=True)
    bg = values[np.argmax(counts)]
    background = np.array([(bg >> 16) & 255, (bg >> 8) & 255, bg & 255]) / 255.0
    differs = np.abs(img - background).max(axis=2) > COLOUR_TOL
    return float(differs.mean())


def check_not_blank(png: Path, min_content: float = MIN_CONTENT) -> float:
    """The content fraction of ``png``; RenderError when under ``min_content`` (a blank or near-blank page)."""
    frac = content_fraction(png)
    if frac < min_content:
        raise RenderError(f"{png} looks blank: {100 * frac:.2f} % of the pixels differ from the background "
                          f"(at least {100 * min_content:.1f} % expected)")
    return frac


def image_size(png: Path) -> tuple[int, int]:
    """(width, height) of an image file."""
    h, w = load_rgb(png).shape[:2]
    return w, h


def check_report(html: Path, png: Path | None = None, window: tuple[int, int] = WINDOW) -> tuple[Path, float]:
    """Render ``html`` and check the screenshot's size and content; returns (png, content fraction)."""
    png = render_screenshot(html, png or Path(html).with_name("screenshot.png"), window)
    if image_size(png) != tuple(window):
        raise RenderError(f"{png} is {image_size(png)} pixels, expected the window size {tuple(window)}")
    return png, check_not_blank(png)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="render a report page in headless Chromium and check it")
    parser.add_argument("html", type=Path, help="the page, e.g. runs/<name>/report/index.html")
    parser.add_argument("--out", type=Path, default=None, help="screenshot (default: screenshot.png beside it)")
    args = parser.parse_args(argv)
    try:
        png, frac = check_report(args.html, args.out)
    except InputError as err:
        print(err, file=sys.stderr)
        return 2
    except RenderError as err:
        print(f"report-check failed: {err}", file=sys.stderr)
        return 1
    w, h = image_size(png)
    print(f"screenshot: {os.path.relpath(png)} ({w}x{h}, {100 * frac:.1f} % of the pixels drawn)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
