"""Plots (issue 12): each plot function returns a matplotlib Figure, writes a PNG only when given
a path, never imports pyplot or switches the global backend, and the PNG has no timestamp."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = r"""
import sys, matplotlib
backend = matplotlib.rcParams._get('backend')  # unresolved: resolving it imports pyplot
from matplotlib.figure import Figure
from tvlqg.design.state_feedback import synthesize
from tvlqg.evaluate.simulate import gains_law, simulate
from tvlqg.evaluate.plots import plot_trajectories
from tvlqg.evaluate.plots_schedule import plot_schedules
from tvlqg.schedule.solve import solve
from tvlqg.schedule.spec import load_schedule_spec
from tvlqg.spec.document import load_spec
p = load_spec(sys.argv[1] + "/examples/paper_example1.toml")
r = simulate(p, gains_law(synthesize(p)), 200, 1, keep_paths=True)
fig = plot_trajectories(p, [("optimal", r)])
assert isinstance(fig, Figure)
plot_trajectories(p, [("optimal", r)], sys.argv[2] + "/a.png")
plot_trajectories(p, [("optimal", r)], sys.argv[2] + "/b.png")
doc = load_schedule_spec(sys.argv[1] + "/examples/auv_surfacing.toml")
sol = solve(doc.problem, max_states=2000)
assert isinstance(plot_schedules(doc.problem, [("optimal", sol.schedule, sol.result.cost)]), Figure)
assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
assert matplotlib.rcParams._get('backend') is backend
print("ok")
"""


@pytest.mark.slow
def test_plots_return_figures_and_leave_pyplot_alone(tmp_path):
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT), str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
    a, b = (tmp_path / "a.png").read_bytes(), (tmp_path / "b.png").read_bytes()
    assert a[:8] == b"\x89PNG\r\n\x1a\n" and a == b
