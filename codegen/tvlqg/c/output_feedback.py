"""`tvlqg generate` for output-feedback specs: the controller of :mod:`tvlqg.c.controller` for the
chosen law plus the estimator tables and API (runtime_c/tvlqg_est.h, templates/estimator_*.j2).

Laws: ``ce`` (certainty equivalence: Theorem 2's law on the estimate) or ``theorem3``
(:mod:`tvlqg.design.theorem3`). Estimators: ``full`` (Lemma 2 corrected, covariance at run time) or
``precomputed`` (gains K_k of :func:`tvlqg.design.moments.closed_loop_moments` for that
law; no covariance, no solve at run time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tvlqg import __version__
from tvlqg.c.controller import render_controller
from tvlqg.c.firmware_layouts import with_layouts
from tvlqg.c.render import ControllerSource, make_environment
from tvlqg.common.datafiles import runtime_sources
from tvlqg.common.errors import SpecError
from tvlqg.common.literals import c_literal
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.design.gains import Gains
from tvlqg.design.moments import closed_loop_moments
from tvlqg.design.state_feedback import synthesize
from tvlqg.design.theorem3 import theorem3
from tvlqg.spec.document import spec_hash
from tvlqg.spec.problem import Problem
from tvlqg.spec.sensor import Sensor
from tvlqg.tables.controller import ESTIMATOR_BOUND, CTables
from tvlqg.tables.estimator import MODES, POINTER_FIELDS, TV_BITS, EstTables, build_est_tables
from tvlqg.tables.memory import (DATA_MODELS, DataModel, descriptor_bytes, instance_bytes,
                                 struct_size)

LAWS = ("ce", "theorem3")
LAW_DOC = {"ce": "certainty-equivalence (optimal state-feedback gains)",
           "theorem3": "Theorem 3 (suboptimal)"}
MODE_DOC = {"runtime": "gain computed from the estimate and the covariance Sigma, carried at run "
                       "time.",
            "precomputed": "gains K_k precomputed offline along the closed loop; no covariance."}
EST_API_VERSION = 2
EST_RUNTIME_FILES = ("tvlqg_est.h", "tvlqg_est_impl.inc", "tvlqg_est_f32.c", "tvlqg_est_f64.c",
                     "tvlqg_ldl.h", "tvlqg_ldl_impl.inc", "tvlqg_ldl_f32.c", "tvlqg_ldl_f64.c")
SHAPES = {"C": "[n][n]", "D": "[n_delays][n][m]", "w_mean": "[n]", "H": "[q][n]", "Cbar": "[n][n]",
          "Dbar": "[n_delays][n][m]", "phi2": "[1]", "w_cov": "[n][n]", "rho": "[n]",
          "Hbar": "[q][n]", "g_var": "[1]", "e_cov": "[q][q]", "K": "[steps][n][q]", "x0": "[n]",
          "x0_cov": "[n][n]"}


def output_feedback_law(p: Problem, s: Sensor, law: str) -> Gains:
    if law not in LAWS:
        raise SpecError("--law", f"expected one of {', '.join(LAWS)}, got {law!r}")
    return synthesize(p) if law == "ce" else theorem3(p, s).gains


def estimator_tables(p: Problem, s: Sensor, gains: Gains, scalar: str, mode: str) -> EstTables:
    if mode not in MODES:
        raise SpecError("--estimator", f"expected one of {', '.join(MODES)}, got {mode!r}")
    K = None
    if mode == "precomputed":
        K = closed_loop_moments(p, s, gains).K
    return build_est_tables(p, s, scalar, mode, K)


def est_descriptor_bytes(dm: DataModel) -> int:
    """sizeof(tvlqg_est_tables_fXX): 8 uint32_t, then the delays pointer and 15 table pointers."""
    return struct_size([(4, 4)] * 8 + [(dm.pointer, dm.pointer)] * 16)


def of_instance_bytes(ct: CTables, et: EstTables, dm: DataModel) -> int:
    """sizeof(<prefix>_of): controller instance, estimator instance (tables, controller and three
    buffer pointers, k), xhat, Sigma, work."""
    n, q, m = et.n, et.q, et.m
    sc = (et.itemsize, dm.double_align if et.itemsize == 8 else et.itemsize)
    ctrl_align = max(dm.pointer, sc[1] if ct.d else 1)
    est = struct_size([(dm.pointer, dm.pointer)] * 5 + [(4, 4)])
    work = (4 * n * q + q * q + q + 3 * n * n + 4 * n + m) if et.mode == "runtime" else (q + 2 * n + m)
    fields = [(instance_bytes(ct, dm), ctrl_align), (est, dm.pointer), (sc[0] * n, sc[1])]
    if et.mode == "runtime":
        fields.append((sc[0] * n * n, sc[1]))
    fields.append((sc[0] * work, sc[1]))
    return struct_size(fields)


@dataclass(frozen=True)
class OFMemoryReport:
    ctrl_table_bytes: int
    est_table_bytes: int
    descriptor_bytes: dict  # data model -> both descriptors
    instance_bytes: dict  # data model -> sizeof(<prefix>_of)

    @property
    def table_bytes(self) -> int:
        return self.ctrl_table_bytes + self.est_table_bytes

    def lines(self, prefix: str) -> list[str]:
        desc = ", ".join(f"{k} {v}" for k, v in self.descriptor_bytes.items())
        ram = ", ".join(f"{k} {v}" for k, v in self.instance_bytes.items())
        return [
            f"flash: {self.table_bytes} bytes of tables ({self.ctrl_table_bytes} gains + "
            f"{self.est_table_bytes} estimator) + descriptors {prefix}_gains and "
            f"{prefix}_est_tables: {desc}",
            f"RAM: {prefix}_of instance {ram} bytes",
        ]


@dataclass(frozen=True)
class OFGenerated:
    source: ControllerSource  # of the inner controller (prefix, ctrl tables, hash)
    est: EstTables
    law: str
    files: dict
    memory: OFMemoryReport

    @property
    def tables(self) -> CTables:
        return self.source.tables


def _lines(a: np.ndarray, scalar: str) -> list[str]:
    rows = a.reshape(-1, a.shape[-1]) if a.ndim else a.reshape(1, 1)
    return [" ".join(c_literal(v, scalar) + "," for v in row) for row in rows]


def render_output_feedback(p: Problem, s: Sensor, *, scalar: str, past_horizon: str,
                           estimator: str = "runtime", law: str = "ce", prefix: str | None = None,
                           spec_hash: str | None = None) -> OFGenerated:
    """All files of one output-feedback controller, in memory."""
    if past_horizon == "stationary":
        raise SpecError("codegen.past_horizon", "output feedback supports 'error' and 'hold' "
                                                "(the estimator has no stationary form)")
    gains = output_feedback_law(p, s, law)
    # the estimator binds the generic runtime's controller and commits or undoes its step itself
    inner = render_controller(p, gains, scalar=scalar, past_horizon=past_horizon, prefix=prefix,
                              spec_hash=spec_hash, step="generic", on_error=ESTIMATOR_BOUND)
    ct = inner.tables
    et = estimator_tables(p, s, gains, scalar, estimator)
    pre = inner.source.prefix
    stored = et.stored()
    def per_step(name):
        return name == "K" or (name in et.per_step and bool(et.varying & (1 << TV_BITS[name])))

    tables = [{"name": name, "shape": ("[steps]" if per_step(name) and name != "K" else "")
               + SHAPES[name], "count": int(a.size), "lines": _lines(a, scalar)}
              for name, a in stored.items()]
    fields = [{"name": f, "value": f"{pre}_est_{f}" if f in stored else "NULL"}
              for f in POINTER_FIELDS]
    ctx = {
        "prefix": pre, "PREFIX": pre.upper(), "sfx": et.suffix, "scalar": scalar,
        "version": __version__, "spec_name": p.name.replace("*/", "* /"),
        "spec_hash": inner.source.spec_hash, "mode": estimator, "law": law,
        "law_doc": LAW_DOC[law], "mode_doc": MODE_DOC[estimator],
        "mode_c": "TVLQG_EST_RUNTIME" if estimator == "runtime" else "TVLQG_EST_PRECOMPUTED",
        "work_macro": "TVLQG_EST_WORK_RUNTIME" if estimator == "runtime" else "TVLQG_EST_WORK_PRECOMPUTED",
        "est_api_version": EST_API_VERSION, "et": et, "tables": tables,
        "descriptor_fields": fields, "varying": et.varying, "table_bytes": et.table_bytes(),
        "demo_steps": min(5, et.steps) if past_horizon == "error" else 5,
    }
    env = make_environment()
    render = lambda name: env.get_template(name).render(**ctx).encode("ascii")  # noqa: E731
    files = dict(inner.files)
    files.update({
        f"{pre}_of.h": render("estimator.h.j2"),
        f"{pre}_of.c": render("estimator.c.j2"),
        f"{pre}_of_data.c": render("estimator_data.c.j2"),
        "CMakeLists.txt": render("estimator_CMakeLists.txt.j2"),
        f"{pre}.mk": render("estimator.mk.j2"),
        "main.c": render("estimator_main.c.j2"),
    })
    files.update({f"runtime/{k}": v for k, v in runtime_sources(EST_RUNTIME_FILES).items()})
    files = with_layouts(files, pre, "output-feedback controller", inner.source.spec_hash)
    mem = OFMemoryReport(
        ctrl_table_bytes=ct.table_bytes(), est_table_bytes=et.table_bytes(),
        descriptor_bytes={dm.name: descriptor_bytes(dm) + est_descriptor_bytes(dm) for dm in DATA_MODELS},
        instance_bytes={dm.name: of_instance_bytes(ct, et, dm) for dm in DATA_MODELS},
    )
    return OFGenerated(source=inner.source, est=et, law=law, files=files, memory=mem)


def render_driver(gen: OFGenerated) -> bytes:
    pre = gen.source.prefix
    return make_environment().get_template("estimator_replay_driver.c.j2").render(
        prefix=pre, PREFIX=pre.upper(), sfx=gen.est.suffix, scalar=gen.est.scalar,
        mode=gen.est.mode, version=__version__,
    ).encode("ascii")


def generate_output_feedback(doc, out_dir, *, scalar=None, past_horizon=None, prefix=None,
                             force=False, estimator="runtime", law="ce") -> OFGenerated:
    """`tvlqg generate` of a loaded output-feedback :class:`tvlqg.spec.document.SpecDocument`."""
    options = dict(doc.codegen)
    if scalar is not None:
        options["scalar"] = scalar
    if past_horizon is not None:
        options["past_horizon"] = past_horizon
    digest = spec_hash(doc.problem, options, doc.sensor)
    gen = render_output_feedback(doc.problem, doc.sensor, scalar=options["scalar"],
                                 past_horizon=options["past_horizon"], estimator=estimator,
                                 law=law, prefix=prefix, spec_hash=digest)
    if out_dir is not None:
        write_tree_atomic(gen.files, out_dir, force=force, spec_hash=digest)
    return gen
