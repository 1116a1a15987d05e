"""report.html in a real browser (issue #24): headless Chromium loads the page with no
console message, the plotly charts are in its DOM, and its screenshot shows them."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.io.report import report_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="Debian's chromium is not installed (.ci/run installs it; CI fails without it)")


def _chromium(page, *args: str) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None, "CI installs chromium (.ci/run)"
    return subprocess.run(
        [CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000", *args,
         page.as_uri()], capture_output=True, text=True, timeout=120)


def _console(proc: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    robot = kr.robots.planar2r()
    problem = kr.Problem(robot, kr.JointLine([0.3, 0.2], [1.4, -0.9]), joint_velocity_limits=None)
    ras = kr.reach_avoid_set(problem, kr.Target(1.0, 0.0, 0.0), eps=0.01)
    fast = ras.fastest([0.0, 0.0])
    run = kr.simulate(problem, ras.controller(), [0.1, 0.5 * float(ras.upper(0.1)[0])],
                      ras.target)
    out = tmp_path_factory.mktemp("report") / "report.html"
    out.write_text(report_html(ras, run, others={"fastest": fast}))
    return out


def test_the_page_is_self_contained(page):
    text = page.read_text()
    # plotly's script is inlined: the page opens on a robot's computer with no network
    assert "<script src=" not in text and "<link " not in text
    assert 'id="phase_plane"' in text and 'id="joints"' in text


def test_chromium_renders_it_with_no_console_message(page):
    proc = _chromium(page, "--dump-dom")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert _console(proc) == []
    # plotly drew its SVG charts: the phase plane and the joints
    assert proc.stdout.count('class="main-svg"') >= 2


def test_a_broken_page_would_be_caught(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><script>throw new Error('bad report');</script></body></html>")
    assert any("bad report" in line for line in _console(_chromium(bad, "--dump-dom")))


def test_the_screenshot_shows_the_plot(page, tmp_path):
    import matplotlib.image

    shot = tmp_path / "report.png"
    proc = _chromium(page, f"--screenshot={shot}", "--window-size=1300,1400")
    assert proc.returncode == 0 and shot.exists(), proc.stderr[-2000:]
    img = matplotlib.image.imread(shot)[..., :3]
    inked = np.mean(img.min(axis=2) < 0.9)  # pixels that are not (nearly) white
    # the filled set and the curves cover a good part of the page; a blank page is ~0
    assert inked > 0.05, inked
    # the set's yellow fill is there (plotly drew the data, not only axes)
    yellow = (img[..., 0] > 0.85) & (img[..., 1] > 0.7) & (img[..., 2] < 0.6)
    assert yellow.mean() > 0.005
