"""The C of a tracking controller in memory: the law of eq. (T3) on [x; z; r] as an ordinary
state-feedback controller (:func:`tvlqg.c.controller.render_controller`, every step and scalar
it has) plus ``<prefix>_tracking.h`` / ``.c``: the integrator, the reference and
``<prefix>_set_reference`` (docs/tracking.md). The design is the case's; nothing is computed
here."""

from __future__ import annotations

from dataclasses import dataclass

from tvlqg import __version__
from tvlqg.c.controller import GeneratedController, render_controller
from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.render import make_environment
from tvlqg.common.errors import TvlqgError
from tvlqg.common.literals import c_literal
from tvlqg.common.reprs import compact_repr
from tvlqg.design.tracking import TrackingDesign, law_problem
from tvlqg.spec.actuator import Actuator
from tvlqg.spec.problem import Problem
from tvlqg.spec.tracking import Tracking
from tvlqg.tables.controller import DEFAULT_STEP
from tvlqg.tables.tracking import TrackingTables, build_tracking_tables


@compact_repr
@dataclass(frozen=True)
class GeneratedTracking:
    """The law's controller (``core``), the tracker's tables and every file (the law's and the
    tracker's)."""

    core: GeneratedController
    tracking: TrackingTables
    files: dict

    @property
    def source(self):
        return self.core.source

    @property
    def tables(self):
        return self.core.tables

    @property
    def memory(self):
        return self.core.memory


def render_tracking(problem: Problem, tracking: Tracking, design: TrackingDesign, *, scalar: str,
                    past_horizon: str, prefix: str | None = None, spec_hash: str | None = None,
                    sample_period: float | None = None, step: str = DEFAULT_STEP,
                    actuator: Actuator | None = None) -> GeneratedTracking:
    """All files of a tracking controller (the law ``design.law`` and the tracker)."""
    core = render_controller(law_problem(problem, tracking), design.law, scalar=scalar,
                             past_horizon=past_horizon, prefix=prefix, spec_hash=spec_hash,
                             sample_period=sample_period, step=step, actuator=actuator)
    tt = build_tracking_tables(problem, tracking, design, scalar, core.tables.past_horizon,
                               actuator)
    p = core.source.prefix
    lit = lambda row: " ".join(c_literal(v, scalar) + "," for v in row)  # noqa: E731
    generic = step == "generic"
    ctx = dict(prefix=p, PREFIX=p.upper(), version=__version__, scalar=scalar,
               spec_name=core.source.spec_name, spec_hash=core.source.spec_hash,
               nx=tt.nx, ny=tt.ny, C_rows=[lit(row) for row in tt.C], r_row=lit(tt.reference),
               profile=tt.profile is not None,
               tracking_crc=f"0x{tt.crc32():08X}UL",
               crc_tables=[{"name": k, "count": int(v.size)} for k, v in tt.table_arrays().items()],
               profile_rows=[] if tt.profile is None else [lit(row) for row in tt.profile],
               profile_steps=0 if tt.profile is None else len(tt.profile),
               bounded=core.tables.bounded,
               u_min=f"{p}_gains.u_min" if generic else f"{p}_u_min",
               u_max=f"{p}_gains.u_max" if generic else f"{p}_u_max",
               reference_doc=(
                   f"the spec's profile r_k (k past its end: the last row) until {p}_set_reference "
                   "sets one, then that one held (the flag f of [x; z; r; f] is 1 while the profile "
                   "is followed: its gain Kf carries the rest of the profile's exact feedforward)"
                   if tt.profile is not None else
                   f"the spec's constant set point after init, changed by {p}_set_reference (the "
                   "law's feedforward Kr r is exact for a reference held from then on)"))
    env = make_environment()
    files = dict(core.files)
    ctx.update(sfx=core.tables.suffix,
               x0_literals=", ".join(c_literal(v, scalar) for v in problem.x0))
    for name, template in ((f"{p}_tracking.h", "tracking.h.j2"),
                           (f"{p}_tracking.c", "tracking.c.j2"), ("main.c", "tracking_main.c.j2")):
        files[name] = env.get_template(template).render(**ctx).encode("ascii")
    files[f"{p}.mk"] = _listed(files[f"{p}.mk"], f"$({p.upper()}_DIR)/{p}_data.c",
                               f" $({p.upper()}_DIR)/{p}_tracking.c")
    files["CMakeLists.txt"] = _listed(files["CMakeLists.txt"], f"STATIC {p}.c {p}_data.c",
                                      f" {p}_tracking.c")
    files = with_layouts(files, p, "tracking controller", core.source.spec_hash)
    return GeneratedTracking(core=core, tracking=tt, files=files)


def _listed(text: bytes, after: str, extra: str) -> bytes:
    """The law's Makefile fragment or CMakeLists with the tracker's source listed after
    ``after`` (its list of the law's sources)."""
    s = text.decode("ascii")
    if s.count(after) != 1:
        raise TvlqgError(f"internal: the law's build file does not list {after!r} once")
    return s.replace(after, after + extra).encode("ascii")
