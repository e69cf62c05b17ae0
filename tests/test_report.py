"""`tvlqg report`: one self-contained HTML page per spec, every case, looked at in headless
Chromium (issue 12, section 3)."""

from __future__ import annotations

import base64
import io
import re
import subprocess

import numpy as np
import pytest
from codegen_helpers import EXAMPLES, tool

from tvlqg.api import synthesize
from tvlqg.cli import main
from tvlqg.spec.document import load_spec

EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*['"](?!data:)""", re.I)


def _report(tmp_path, spec, capsys, *extra):
    out = tmp_path / "report.html"
    status = main(["report", str(spec), "-o", str(out), "--runs", "200", "-q", *extra])
    captured = capsys.readouterr()
    return status, out, captured


def _images(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)",
                                                   page)]


def test_state_feedback_page_has_every_section_and_is_self_contained(tmp_path, capsys):
    status, out, _ = _report(tmp_path, EXAMPLES / "paper_example1.toml", capsys)
    assert status == 0
    page = out.read_text()
    for title in ("Problem, existence check and exact cost", "Gains over time",
                  "Closed loop: Monte Carlo", "Generated C: flash and RAM",
                  "Verification: C against the golden model"):
        assert title in page
    assert not EXTERNAL.search(page)  # nothing loaded from outside the page
    J = synthesize(load_spec(EXAMPLES / "paper_example1.toml")).J_opt
    assert f"J* = {J:.10g}" in page  # synth's own line, computed independently here
    assert "RESULT: PASS (bit-exact)" in page
    images = _images(page)
    assert len(images) == 2 and all(png.startswith(b"\x89PNG\r\n\x1a\n") for png in images)
    assert list(tmp_path.iterdir()) == [out]  # the work files stay out of the user's folder


@pytest.mark.slow
def test_schedule_page_has_the_timeline(tmp_path, capsys):
    status, out, _ = _report(tmp_path, EXAMPLES / "auv_surfacing.toml", capsys)
    assert status == 0
    page = out.read_text()
    assert "Sensor schedule" in page and "optimal schedule:" in page
    assert len(_images(page)) == 1  # the timeline (schedule specs have no simulate --plot)
    assert "Gains over time" not in page  # a schedule spec has no synth section


def test_bad_spec_one_line_exit_2_nothing_written(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "paper_example1.toml").read_text().replace(
        "R = [[1.0]]", "R = [[-1.0]]"))
    status, out, captured = _report(tmp_path, bad, capsys)
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "cost.R" in lines[0], captured.err
    assert not out.exists()


@pytest.mark.slow
def test_page_renders_in_headless_chromium(tmp_path, capsys):
    """The page as a browser draws it: the screenshot has the text and the plots' colours."""
    from matplotlib.image import imread

    status, out, _ = _report(tmp_path, EXAMPLES / "paper_example1.toml", capsys)
    assert status == 0
    shot = tmp_path / "shot.png"
    subprocess.run([tool("chromium"), "--headless", "--no-sandbox", "--disable-gpu",
                    "--hide-scrollbars", "--window-size=1100,2600", f"--screenshot={shot}",
                    out.as_uri()], check=True, capture_output=True, timeout=120)
    img = imread(io.BytesIO(shot.read_bytes()))[..., :3]
    assert img.shape[:2] == (2600, 1100)
    ink = np.any(img < 0.5, axis=2).mean()  # dark pixels: text, axes
    assert 0.005 < ink < 0.5, ink
    blue = (img[..., 2] > 0.55) & (img[..., 0] < 0.35)  # matplotlib's tab:blue lines
    orange = (img[..., 0] > 0.9) & (img[..., 1] > 0.4) & (img[..., 1] < 0.65) & (img[..., 2] < 0.3)
    assert blue.sum() > 500 and orange.sum() > 500, (blue.sum(), orange.sum())
