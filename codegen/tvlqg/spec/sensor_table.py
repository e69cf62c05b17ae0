"""The ``[sensor]`` table and ``initial.x0_cov`` of a spec -> validated
:class:`tvlqg.spec.sensor.Sensor`.

    [sensor]
    C = [[1.0]]          # q x n, constant or a list of N+1 matrices (required; seed: H)
    Cbar = [[0.5]]       # q x n, multiplies g_k x_k (optional, default 0; seed: Hbar)
    g_var = 0.1          # E[g_k^2] >= 0, number or list of N+1 (optional, default 0)
    v_cov = [[0.2]]      # Cov(v_k): q x q symmetric positive definite (required; seed: e_k)
    [initial]
    x0_cov = [[0.25]]    # Cov(x_0): n x n symmetric PSD, constant (optional, default 0)

Parsed with the shared field parsers of :mod:`tvlqg.spec.fields`, so errors name the field path
(``sensor.C[3]``) exactly like the rest of the spec (docs/spec_format.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from tvlqg.common import limits
from tvlqg.common.errors import SpecError
from tvlqg.spec import fields as sf
from tvlqg.spec.problem import Problem
from tvlqg.spec.renamed import refuse_old_keys, refuse_old_keywords
from tvlqg.spec.sensor import Sensor

SENSOR_KEYS = ("C", "Cbar", "g_var", "v_cov")
# key in the hashed content -> Sensor attribute (the hash keeps the seed's symbols)
SENSOR_HASH_KEYS = {"H": "C", "Hbar": "Cbar", "g_var": "g_var", "e_cov": "v_cov",
                    "x0_cov": "x0_cov"}


def sensor_from_document(doc: Mapping[str, Any], problem: Problem,
                         base_dir: Path | None) -> Sensor | None:
    """The sensor of a spec document whose problem part is already validated (None if the
    document has no ``[sensor]`` table)."""
    initial = doc.get("initial", {})
    if "sensor" not in doc:
        if isinstance(initial, Mapping) and "x0_cov" in initial:
            raise SpecError("initial.x0_cov", "only used with a [sensor] table (without one the "
                                              "controller measures x_0 exactly)")
        return None
    if problem.N is not None:
        raise SpecError("cost.N", "the state-input cross weight is not read with sensors (their "
                                  "laws and costs weigh x and u apart); remove cost.N")
    if problem.infinite:
        raise SpecError("horizon", 'output feedback ([sensor]) needs a finite horizon N, not '
                                   '"infinite" (the estimator gain varies with the estimate)')
    tbl = sf.table(doc["sensor"], "sensor")
    refuse_old_keys(tbl, "sensor")
    sf.check_keys(tbl, "sensor", SENSOR_KEYS, required=("C", "v_cov"))
    n, T = problem.n, problem.steps

    def tv(key: str, ndim: int) -> sf.TimeField:
        return sf.time_varying(tbl[key], f"sensor.{key}", ndim, T, base_dir)

    n_dim = sf.Dim("n", n, "plant.A")
    H = tv("C", 2)
    h0 = H.items[0]
    if h0.shape[1] != n:
        raise SpecError(H.at(0), f"expected q x {n} ({n_dim}), got {sf.shape_text(h0.shape)}")
    q_dim = sf.Dim("q", h0.shape[0], H.at(0))
    q = q_dim.size
    H.check_shape((q_dim, n_dim))
    _check_sizes(problem, q, H.at(0))
    Hbar_a = np.zeros((T, q, n))
    if "Cbar" in tbl:
        Hbar = tv("Cbar", 2)
        Hbar.check_shape((q_dim, n_dim))
        Hbar_a = Hbar.stacked(T)
    g_var_a = np.zeros(T)
    if "g_var" in tbl:
        g_var = tv("g_var", 0)
        g_var_a = g_var.stacked(T)
        negative = np.flatnonzero(g_var_a < 0)
        if len(negative):
            k = int(negative[0])
            raise SpecError(g_var.at(k), f"must be >= 0 (it is E[g_k^2]), got {float(g_var_a[k])!r}")
    e_cov = tv("v_cov", 2)
    e_cov.check_shape((q_dim, q_dim))
    e_cov_a = sf.symmetrized(e_cov, e_cov.stacked(T))
    try:
        sf.check_definite(e_cov, e_cov_a)
    except SpecError as exc:  # say why definiteness is needed
        raise SpecError(exc.field, f"{exc.reason}; the estimator needs every measurement noisy "
                                   "(e_cov > 0 keeps the innovation covariance invertible)") from None

    x0_cov_a = np.zeros((n, n))
    if isinstance(initial, Mapping) and "x0_cov" in initial:
        x0 = sf.TimeField("initial.x0_cov",
                          (sf.constant(initial["x0_cov"], "initial.x0_cov", 2, base_dir),), False)
        x0.check_shape((n_dim, n_dim))
        x0_cov_a = sf.symmetrized(x0, x0.items[0][np.newaxis])
        sf.check_semidefinite(x0, x0_cov_a)
        x0_cov_a = x0_cov_a[0]
    arrays = dict(C=H.stacked(T), Cbar=Hbar_a, g_var=g_var_a, v_cov=e_cov_a, x0_cov=x0_cov_a)
    for arr in arrays.values():
        arr.setflags(write=False)
    return Sensor(**arrays)


def _check_sizes(problem: Problem, q: int, q_field: str) -> None:
    """Refuse an output-feedback spec whose design (and the state-feedback work under it) needs
    more memory than the limit, naming the horizon or the number of measurements."""
    n, m, d, T = problem.n, problem.m, problem.d, problem.steps

    def work(T: int, q: int) -> limits.Work:
        return limits.delay_lqg_work(n, m, d, T, "coupled") + limits.sensor_work(n, m, d, q, T)

    total = work(T, q)
    if limits.fits(total):
        return
    dims = f"n = {n}, m = {m}, d = {d}, q = {q}"
    limits.check_largest(total, [
        ("horizon", f"{problem.horizon} steps with a [sensor] ({dims}) need", work(1, q)),
        (q_field, f"{q} measurements ({dims}, N = {problem.horizon}) need", work(T, 1))])


def make_sensor(problem: Problem, C=None, v_cov=None, Cbar=None, g_var=None, x0_cov=None,
                **old) -> Sensor:
    """Python API: a :class:`Sensor` for ``problem`` from numpy arrays, validated like a spec's
    ``[sensor]`` table (errors name ``sensor.C``, ``initial.x0_cov``, ...). The old keywords
    ``H``, ``Hbar``, ``e_cov`` are refused naming the new ones."""
    refuse_old_keywords(old, "make_sensor")
    if old:
        raise TypeError(f"make_sensor() got an unexpected keyword argument {next(iter(old))!r}")
    tbl = {key: value for key, value in
           (("C", C), ("Cbar", Cbar), ("g_var", g_var), ("v_cov", v_cov)) if value is not None}
    doc: dict[str, Any] = {"sensor": tbl}
    if x0_cov is not None:
        doc["initial"] = {"x0_cov": x0_cov}
    return sensor_from_document(doc, problem, base_dir=None)


def sensor_hash_content(sensor: Sensor) -> dict:
    """The sensor's stored arrays as nested lists, for :func:`tvlqg.spec.document.spec_hash`."""
    return {f"sensor.{key}": np.asarray(getattr(sensor, attr), dtype=np.float64).tolist()
            for key, attr in SENSOR_HASH_KEYS.items()}
