"""`tvlqg report`: one self-contained HTML page per spec, every case: its structure read back
with html.parser (every table a <table>, the spec's text escaped, nothing printed twice, the
commands runnable as shown) and the page as headless Chromium lays it out."""

from __future__ import annotations

import base64
import io
import json
import re
import shlex
import shutil
import subprocess
from html.parser import HTMLParser

import control
import numpy as np
import pytest
from codegen_helpers import EXAMPLES

from tvlqg.api import synthesize
from tvlqg.cases import CASES
from tvlqg.cases.sensors import designed, estimator_for
from tvlqg.evaluate.sensing_simulate import simulate_sensing
from tvlqg.cli import main, report
from tvlqg.evaluate.plots import plot_gains
from tvlqg.evaluate.report_html import lines_html, mapping_html
from tvlqg.spec.document import load_spec

EXTERNAL = re.compile(r"""(?:src|href)\s*=\s*['"](?!data:)""", re.I)

# a state-feedback spec with an infinite horizon, no delay and no multiplicative noise (its
# stationary gain is python-control's dlqr), names, a sample period and a description that
# tries to inject HTML
INFINITE = """\
name = "inf_demo"
description = "a <b>bold</b> & \\"quoted\\" <script>alert(1)</script> description"
horizon = "infinite"

[plant]
A = [[1.1, 0.2], [0.0, 0.9]]
dt = 0.25
state_names = ["pos", "vel"]
input_names = ["force"]

[plant.B]
0 = [[0.0], [1.0]]

[noise]
w_cov = [[0.01, 0.0], [0.0, 0.01]]

[cost]
Q = [[1.0, 0.0], [0.0, 0.5]]
R = [[2.0]]

[initial]
x0 = [1.0, 0.0]
"""


class Page(HTMLParser):
    """The parts of a page the tests look at: element tags, tables as rows of cell texts (a
    nested table is its own entry), paragraphs, the commands (pre.cmd), the images' attributes,
    and that the elements are well nested."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.tags, self.tables, self.paragraphs, self.commands, self.images = [], [], [], [], []
        self.pres, self.text = [], []
        self._stack, self._open, self._cells, self._p, self._pre = [], [], [], None, None
        self.feed(text)
        assert self._stack == [], self._stack

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append(tag)
        if tag in ("img", "meta"):
            self.images += [attrs] if tag == "img" else []
            return
        self._stack.append(tag)
        if tag == "table":
            self.tables.append([])
            self._open.append(self.tables[-1])
        elif tag == "tr":
            self._open[-1].append([])
        elif tag in ("td", "th"):
            self._cells.append([])
        elif tag == "p":
            self._p = []
        elif tag == "pre":
            self.pres.append(attrs.get("class"))
            self._pre = []

    def handle_endtag(self, tag):
        assert self._stack and self._stack[-1] == tag, (self._stack, tag)  # well nested
        self._stack.pop()
        if tag == "table":
            self._open.pop()
        elif tag in ("td", "th"):
            text = "".join(self._cells.pop()).strip()
            self._open[-1][-1].append(text)
            if self._cells:
                self._cells[-1].append(text)
        elif tag == "p":
            self.paragraphs.append("".join(self._p))
            self._p = None
        elif tag == "pre":
            self.commands.append("".join(self._pre))
            self._pre = None

    def handle_data(self, data):
        self.text.append(data)
        for buf in (self._cells[-1] if self._cells else None, self._p, self._pre):
            if buf is not None:
                buf.append(data)


def _report(tmp_path, spec, capsys, *extra):
    out = tmp_path / "report.html"
    status = main(["report", str(spec), "-o", str(out), "--runs", "200", "-q", *extra])
    captured = capsys.readouterr()
    return status, out, captured


def _images(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)",
                                                   page)]


def _data_table(page: Page, first_header: str) -> list[list[str]]:
    tables = [t for t in page.tables if t and t[0] and t[0][0] == first_header]
    assert len(tables) == 1, [t[0] for t in page.tables if t]
    return tables[0]


def _check_structure(text: str) -> Page:
    """What every page must be: self-contained, no pipe table or CLI block, each paragraph
    once, commands shown in full."""
    page = Page(text)
    assert not EXTERNAL.search(text)  # nothing loaded from outside the page
    assert set(page.pres) == {"cmd"}  # the only preformatted blocks are the commands
    lines = [line.strip() for line in "".join(page.text).splitlines()]
    assert not [line for line in lines if line.startswith("|")]  # every table a <table>
    dup = {p for p in page.paragraphs if page.paragraphs.count(p) > 1}
    assert not dup, dup  # nothing printed twice
    for cmd in page.commands:
        assert cmd.startswith("tvlqg ") and "…" not in cmd and "..." not in cmd
        assert "tvlqg-report-" not in cmd  # no work folder shown
    return page


def test_state_feedback_page_reads_as_a_page(tmp_path, capsys):
    status, out, _ = _report(tmp_path, EXAMPLES / "paper_example1.toml", capsys)
    assert status == 0
    text = out.read_text()
    page = _check_structure(text)
    h2 = re.findall(r"<h2>(.*?)</h2>", text)
    assert h2 == ["The spec", "Problem, existence check and exact cost", "Gains",
                  "Closed loop: Monte Carlo against the exact expected cost",
                  "Generated C: flash and RAM",
                  "Verification: C against the golden model, bit for bit"]
    # the spec at the top: its name, description and matrices as the file has them
    assert "<h1>example1</h1>" in text and "C scalar double;" in text
    assert "Seed 000, Example 1: scalar plant, input delays 0 and 5, N = 30" in page.paragraphs
    assert ["-0.5"] in page.tables[[i for i, t in enumerate(page.tables)
                                     if ["0.8"] in t][0]]  # u_past, one entry a row
    J = synthesize(load_spec(EXAMPLES / "paper_example1.toml")).J_opt
    assert any(p.startswith(f"J* = {J:.10g}") for p in page.paragraphs)  # computed here
    assert "RESULT: PASS (bit-exact)" in page.paragraphs
    # the Monte Carlo table: a header, two laws, six columns each
    mc = _data_table(page, "law")
    assert mc[0] == ["law", "estimator", "MC mean", "std err", "exact E[J]", "(MC-exact)/se"]
    assert [r[0] for r in mc[1:]] == ["optimal", "delay-ignoring"]
    assert all(len(r) == 6 for r in mc)
    # the gains summary: every entry of Kx and Ku, its first, smallest, largest, last value
    g = synthesize(load_spec(EXAMPLES / "paper_example1.toml")).gains
    gains = _data_table(page, "gain")
    assert gains[0] == ["gain", "at k = 0", "smallest", "largest", "at k = 30"]
    row = dict((r[0], [float(x) for x in r[1:]]) for r in gains[1:])
    assert set(row) == {"Kx[0,0]"} | {f"Ku[{j}][0,0]" for j in range(5)}
    for j in range(5):
        v = g.Ku[:, j, 0, 0]
        np.testing.assert_allclose(row[f"Ku[{j}][0,0]"], [v[0], v.min(), v.max(), v[-1]],
                                   rtol=1e-5, atol=1e-12)
    # flash and RAM of both builds; the tables are the same entries in 4 and 8 bytes
    builds = {r[0]: r[1:] for r in _data_table(page, "build")[1:]}
    assert set(builds) == {"float", "double (this build)"}
    kb = {k: float(v[0].split()[0]) * (1000 if v[0].endswith("kB") else 1)
          for k, v in builds.items()}
    assert abs(kb["double (this build)"] - 2 * kb["float"]) <= 100  # rounding to 0.1 kB
    images = _images(text)
    assert len(images) == 2 and all(png.startswith(b"\x89PNG\r\n\x1a\n") for png in images)
    assert len({img["alt"] for img in page.images}) == 2
    assert list(tmp_path.iterdir()) == [out]  # the work files stay out of the user's folder


def test_the_commands_run_as_shown(tmp_path, capsys, monkeypatch):
    """Copy the synth command off the page, run it in a fresh folder: it prints what the
    section shows and writes the file it names."""
    status, out, _ = _report(tmp_path, EXAMPLES / "paper_example1.toml", capsys)
    page = Page(out.read_text())
    synth = [c for c in page.commands if c.startswith("tvlqg synth ")]
    assert len(synth) == 1
    argv = shlex.split(synth[0])[1:]
    (tmp_path / "here").mkdir()
    monkeypatch.chdir(tmp_path / "here")
    argv[1] = str(EXAMPLES / "paper_example1.toml")  # the spec path as given, from this folder
    assert main(argv) == 0
    printed = [line for line in capsys.readouterr().out.splitlines()
               if line.strip() and not line.startswith("wrote ")]
    assert printed and all(line.strip() in page.paragraphs for line in printed)
    assert "Kx" in json.loads((tmp_path / "here" / "synth.json").read_text())


def test_infinite_horizon_spec_escaped_gains_table_seconds(tmp_path, capsys):
    """The spec's text is escaped; a stationary law is a table (python-control's dlqr gain, no
    empty gain axes); the trajectories' time axis is in seconds (dt = 0.25)."""
    spec = tmp_path / "inf.toml"
    spec.write_text(INFINITE)
    status, out, _ = _report(tmp_path, spec, capsys, "--scalar", "float")
    assert status == 0, _
    text = out.read_text()
    page = _check_structure(text)
    for tag in ("b", "script"):
        assert tag not in page.tags  # the description's markup stays text
    assert 'a <b>bold</b> & "quoted" <script>alert(1)</script> description' in page.paragraphs
    K, _S, _E = control.dlqr(np.array([[1.1, 0.2], [0.0, 0.9]]), np.array([[0.0], [1.0]]),
                             np.diag([1.0, 0.5]), np.array([[2.0]]))
    gains = _data_table(page, "gain")
    assert gains[0] == ["gain", "value"]
    assert [r[0] for r in gains[1:]] == ["Kx[force,pos]", "Kx[force,vel]"]
    np.testing.assert_allclose([float(r[1]) for r in gains[1:]], K[0], rtol=1e-5)
    assert [img["alt"] for img in page.images] == ["simulate"]  # no gains figure
    builds = _data_table(page, "build")
    assert [r[0] for r in builds[1:]] == ["float (this build)", "double"]  # --scalar float
    assert any(c.endswith("--scalar float") for c in page.commands if " verify " in c)
    assert any(p.startswith("verify inf_demo (float,") for p in page.paragraphs)


def test_printed_lines_become_tables_and_paragraphs():
    lines = ["title <i>", "| law | MC mean |", "|---|---:|", "| a & b | 1.5 |", "| c | 2e-3 |",
             "baseline greedy (period 6): 0.134 (+5.71%)", "baseline all: 0.15 (+14.4%)",
             "  indented & more"]
    page = Page(lines_html(lines))
    assert page.paragraphs == ["title <i>", "indented & more"] and "i" not in page.tags
    assert page.tables == [[["law", "MC mean"], ["a & b", "1.5"], ["c", "2e-3"]],
                           [["baseline", "cost", "against the design"],
                            ["greedy (period 6)", "0.134", "+5.71%"],
                            ["all", "0.15", "+14.4%"]]]


def test_spec_values_escaped_small_matrices_shown_large_ones_summarized():
    doc = {"plant": {"A": [[1.0, 2.5], [0.0, -1e-9]], "<x>": "a & <b>"},
           "big": [[float(i + j) for j in range(13)] for i in range(2)],
           "sensors": [{"name": "s&1", "C": [[1.0]]}]}
    page = Page(mapping_html(doc))
    assert "b" not in page.tags and "x" not in page.tags
    cells = [c for t in page.tables for row in t for c in row]
    assert "a & <b>" in cells and "<x>" in cells and "s&1" in cells
    assert ["1", "2.5"] in [r for t in page.tables for r in t]  # A, a row per matrix row
    assert "2 x 13 values, from 0 to 13" in cells  # too wide to show entry by entry


def test_gains_figure_in_seconds_and_integer_steps():
    """With dt the x data are k dt in seconds; without, k with integer ticks only."""
    Kx = np.linspace(0.0, 1.0, 5).reshape(5, 1, 1)
    Ku = np.zeros((5, 0, 1, 1))
    fig = plot_gains("g", Kx, Ku, dt=0.5)
    ax = fig.axes[0]
    np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), [0.0, 0.5, 1.0, 1.5, 2.0])
    assert "(s)" in ax.get_xlabel()
    fig = plot_gains("g", Kx, Ku)
    ax = fig.axes[0]
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if 0 <= t <= 4]
    assert ticks and all(float(t).is_integer() for t in ticks) and ax.get_xlabel() == "k"
    Kx12 = np.zeros((5, 3, 4))
    fig = plot_gains("g", Kx12, Ku)
    assert len(fig.axes[0].get_legend().get_texts()) == 12  # every line named


@pytest.mark.parametrize("cross", [True, False])
def test_large_tables_warn_and_name_the_cheaper_build(tmp_path, capsys, monkeypatch, cross):
    """Without the cross compiler the table and the warning give the tables' bytes only."""
    monkeypatch.setattr(report, "LARGE_TABLES", 1000)  # Example 1's double tables: 1776 B
    if not cross:
        monkeypatch.setattr(report, "_has_cross_compiler", lambda: False)
    elif shutil.which("arm-none-eabi-gcc") is None:
        pytest.skip("arm-none-eabi-gcc is not installed")
    status, out, _ = _report(tmp_path, EXAMPLES / "paper_example1.toml", capsys)
    assert status == 0
    page = Page(out.read_text())
    warn = [p for p in page.paragraphs if p.startswith("This build's tables take 1.8 kB")]
    assert len(warn) == 1 and "Cheaper: float" in warn[0], page.paragraphs
    assert warn[0].endswith("(generate --scalar).")  # state feedback has no --estimator
    table = _data_table(page, "build")
    builds = {r[0]: r for r in table[1:]}
    if cross:
        assert f"float {builds['float'][2]} in all" in warn[0]
        assert builds["float"][3] == "52 B"  # docs/firmware.md's table: instance RAM, float
    else:
        assert f"float {builds['float'][1]} of tables" in warn[0]
        assert "not installed" in table[0][2] and builds["float"][2] == ""


@pytest.mark.slow
def test_schedule_page_has_the_timeline_and_baselines(tmp_path, capsys):
    status, out, _ = _report(tmp_path, EXAMPLES / "auv_surfacing.toml", capsys)
    assert status == 0
    text = out.read_text()
    page = _check_structure(text)
    assert "Sensor schedule" in text and any(p.startswith("optimal schedule:")
                                             for p in page.paragraphs)
    assert [img["alt"] for img in page.images] == ["schedule"]
    assert "<h2>Gains</h2>" not in text  # a schedule spec has no synth section
    base = _data_table(page, "baseline")
    assert [r[0] for r in base[1:]] == ["greedy", "periodic", "evenly_spaced"]
    builds = {r[0]: r for r in _data_table(page, "build")[1:]}
    assert len(builds) == 4 and "double, precomputed estimator (this build)" in builds
    warn = [p for p in page.paragraphs if p.startswith("This build's tables take")]
    assert len(warn) == 1 and "float, runtime estimator" in warn[0]


@pytest.mark.slow
def test_sensing_page_prints_the_schedule_once(tmp_path, capsys):
    """The sensing synth prints the search's lines that schedule prints: shown once, under
    the schedule."""
    status, out, _ = _report(tmp_path, EXAMPLES / "wireless_forever.toml", capsys)
    assert status == 0
    text = out.read_text()
    page = _check_structure(text)
    schedule_part = text.split("<h2>Sensor schedule</h2>")[1]
    assert "period 3: wired wired radio" in schedule_part
    assert text.count("period 3: wired wired radio") == 1
    assert [r[0] for r in _data_table(page, "baseline")[1:]][0] == "all sensors every step"
    assert [img["alt"] for img in page.images] == ["schedule", "simulate"]  # trajectories too


@pytest.mark.slow
def test_sensing_simulate_plots_trajectories_from_the_same_draws(tmp_path, capsys):
    """simulate --plot of a finite sensing spec: the kept paths come from the same draws (the
    same costs to the bit), start at x_0 ~ N(x0, x0_cov), and are drawn as a PNG."""
    spec = EXAMPLES / "wireless_process.toml"
    png = tmp_path / "t.png"
    assert main(["simulate", str(spec), "--runs", "50", "--plot", str(png), "-q"]) == 0
    assert png.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    assert f"wrote {png}" in capsys.readouterr().out
    doc = CASES["sensors"].load(spec)
    des = designed(doc)
    filt = estimator_for(des.sp, des.schedule, des.gains)
    plain = simulate_sensing(des.sp, des.schedule, filt.gains, des.gains, 400, 3)
    kept = simulate_sensing(des.sp, des.schedule, filt.gains, des.gains, 400, 3, keep=True)
    np.testing.assert_array_equal(plain.costs, kept.costs)
    p = des.sp.plant
    assert plain.x is None and kept.x.shape == (400, p.steps + 1, p.n)
    assert kept.u.shape == (400, p.steps, p.m)
    se = np.sqrt(np.diag(des.sp.x0_cov) / 400)
    assert np.all(np.abs(kept.x[:, 0].mean(axis=0) - p.x0) <= 4 * se + 1e-12)


def test_a_scalar_the_spec_cannot_take_is_refused_first(tmp_path, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr(report, "_run_command", lambda argv: ran.append(argv) or (0, "", ""))
    status, out, captured = _report(tmp_path, EXAMPLES / "wireless_forever.toml", capsys,
                                    "--scalar", "q15")
    assert status == 2 and not out.exists()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "--scalar: q15" in lines[0] and "Traceback" not in captured.err
    assert "finite horizon" in lines[0]  # fixed point with sensors is proved over a horizon
    assert ran == []  # refused before any section ran


def test_bad_spec_one_line_exit_2_nothing_written(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "paper_example1.toml").read_text().replace(
        "R = [[1.0]]", "R = [[-1.0]]"))
    status, out, captured = _report(tmp_path, bad, capsys)
    assert status == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "cost.R" in lines[0], captured.err
    assert not out.exists()


def _chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        pytest.skip("chromium is not installed (make test installs it: mk/system-packages.txt)")
    return path


# measures the laid-out page and writes the result where --dump-dom shows it
MEASURE = """<script>
window.addEventListener('load', () => {
  const body = document.body.getBoundingClientRect();
  const wide = [...document.querySelectorAll('body *')].filter(e => {
    const r = e.getBoundingClientRect(); return r.width > 0 && r.right > body.right + 0.5; })
    .map(e => e.tagName + ':' + Math.round(e.getBoundingClientRect().right));
  const widths = [...document.images].map(i => Math.round(i.getBoundingClientRect().width));
  const out = document.createElement('pre');
  out.id = 'measured';
  out.textContent = JSON.stringify({wide, widths, body: Math.round(body.right),
    scroll: document.documentElement.scrollWidth, inner: window.innerWidth});
  document.body.appendChild(out);
});
</script>"""


def _layout(chromium, page_path, tmp_path, width):
    probe = tmp_path / f"probe-{width}.html"
    probe.write_text(page_path.read_text().replace("</body>", MEASURE + "</body>"))
    dom = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                          f"--window-size={width},2000", "--dump-dom", probe.as_uri()],
                         check=True, capture_output=True, text=True, timeout=120).stdout
    m = re.search(r"<pre id=\"measured\">(.*?)</pre>", dom, re.S)
    assert m, dom[-2000:]
    return json.loads(m[1].replace("&quot;", '"').replace("&amp;", "&"))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_example1", "output_feedback"])
def test_page_lays_out_in_headless_chromium(tmp_path, capsys, name):
    """As Chromium lays the page out: no element wider than the body, no horizontal scroll,
    every figure the same width; on a narrow window the figures shrink with the page."""
    chromium = _chromium()
    status, out, _ = _report(tmp_path, EXAMPLES / f"{name}.toml", capsys)
    assert status == 0
    wide = _layout(chromium, out, tmp_path, 1000)
    assert wide["wide"] == [] and wide["scroll"] <= wide["inner"], wide
    assert len(wide["widths"]) >= 2 and len(set(wide["widths"])) == 1, wide
    assert wide["widths"][0] == report.FIGURE_WIDTH
    narrow = _layout(chromium, out, tmp_path, 600)
    assert narrow["scroll"] <= narrow["inner"], narrow
    assert len(set(narrow["widths"])) == 1 and narrow["widths"][0] < report.FIGURE_WIDTH


@pytest.mark.slow
def test_page_renders_in_headless_chromium(tmp_path, capsys):
    """The page as a browser draws it: text and the plots' colours, and a blank right margin
    (nothing runs past the page)."""
    from matplotlib.image import imread

    chromium = _chromium()
    status, out, _ = _report(tmp_path, EXAMPLES / "paper_example1.toml", capsys)
    assert status == 0
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                    "--hide-scrollbars", "--window-size=1100,2600", f"--screenshot={shot}",
                    out.as_uri()], check=True, capture_output=True, timeout=120)
    img = imread(io.BytesIO(shot.read_bytes()))[..., :3]
    assert img.shape[:2] == (2600, 1100)
    ink = np.any(img < 0.5, axis=2).mean()  # dark pixels: text, axes
    assert 0.005 < ink < 0.5, ink
    blue = (img[..., 2] > 0.55) & (img[..., 0] < 0.35)  # matplotlib's tab:blue lines
    orange = (img[..., 0] > 0.9) & (img[..., 1] > 0.4) & (img[..., 1] < 0.65) & (img[..., 2] < 0.3)
    assert blue.sum() > 500 and orange.sum() > 500, (blue.sum(), orange.sum())
    # the body is FIGURE_WIDTH + 40 px wide and centred: the outer 50 px on each side are blank
    margin = (1100 - (report.FIGURE_WIDTH + 40)) // 2 - 30
    assert margin > 10
    assert np.all(img[:, -margin:] > 0.97) and np.all(img[:, :margin] > 0.97)
