"""The several-delay methods (tvlqg.design.chandrasekhar, tvlqg.design.shifted), each in both
implementations (the compiled kernel of tvlqg.common.kernel and the numpy loops), against the
dense DP on the augmented state (tests/reference_dp.py), on the same random specs of each method's
class; the picker (design.state_feedback.synthesis_method) and its fallbacks to the coupled
recursion."""

from __future__ import annotations

import dataclasses
from dataclasses import replace

import numpy as np
import pytest

import tvlqg

from problem_factory import random_problem
from reference_dp import solve_reference
from tvlqg.common.errors import SynthesisError
from tvlqg.common import kernel
from tvlqg.design import chandrasekhar, shifted
from tvlqg.design.state_feedback import synthesis_method, synthesize
from tvlqg.spec.problem import Problem

TOL = 1e-10
IMPLEMENTATIONS = ["kernel", "numpy"]


def compiled(impl: str) -> bool:
    """The ``compiled`` argument of the methods for ``impl``; the kernel's runs are skipped when
    TVLQG_NO_KERNEL is set (the numpy runs then cover the fallback) or no C compiler is
    installed, and must load otherwise."""
    if impl == "numpy":
        return False
    if kernel.disabled() or kernel.compiler() is None:
        pytest.skip("no compiled kernel: TVLQG_NO_KERNEL set or no C compiler")
    assert kernel.library() is not None, "the kernel did not build or load"
    return True


def method(name: str, impl: str):
    fn = {"chandrasekhar": chandrasekhar.chandrasekhar_gains, "shifted": shifted.shifted_gains}[name]
    flag = compiled(impl)
    return lambda p: fn(p, compiled=flag)


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


def assert_matches_dp(g, p):
    ref = solve_reference(p)
    assert rel(g.Kx, ref.Kx) < TOL
    assert rel(g.Ku, ref.Ku) < TOL
    assert rel(g.k_off, ref.k_off) < TOL
    assert abs(g.J_opt - ref.J_opt) < TOL * max(1.0, abs(ref.J_opt))
    assert np.allclose(g.omega_min_eig, np.linalg.eigvalsh(ref.Omega)[:, 0], rtol=1e-9, atol=1e-12)


def constant(p: Problem, keep_w_cov: bool = True, shrink: float = 1.0) -> Problem:
    """``p`` with its step-0 data at every step (w_cov still time-varying if ``keep_w_cov``)."""
    T = p.steps
    rep = lambda a: np.repeat(a[:1], T, axis=0)  # noqa: E731
    return replace(p, A=shrink * rep(p.A), Abar=shrink * rep(p.Abar),
                   B=np.repeat(p.B[:, :1], T, axis=1), Bbar=np.repeat(p.Bbar[:, :1], T, axis=1),
                   phi2=rep(p.phi2), w_mean=rep(p.w_mean), rho=rep(p.rho), Q=rep(p.Q), R=rep(p.R),
                   w_cov=p.w_cov if keep_w_cov else rep(p.w_cov))


def additive(p: Problem, how: str) -> Problem:
    """No multiplicative noise, three ways: no Abar/Bbar; phi2 = rho = 0; Abar/Bbar zero only at
    the steps where phi2 or rho is not."""
    if how == "no matrices":
        return replace(p, Abar=0 * p.Abar, Bbar=0 * p.Bbar)
    if how == "no noise":
        return replace(p, phi2=0 * p.phi2, rho=0 * p.rho)
    off = np.arange(p.steps) % 2 == 0  # even steps: matrices off; odd steps: noise off
    Abar, Bbar, phi2, rho = p.Abar.copy(), p.Bbar.copy(), p.phi2.copy(), p.rho.copy()
    Abar[off], Bbar[:, off] = 0.0, 0.0
    phi2[~off], rho[~off] = 0.0, 0.0
    return replace(p, Abar=Abar, Bbar=Bbar, phi2=phi2, rho=rho)


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("how", ["no matrices", "no noise"])
def test_chandrasekhar_matches_the_dense_dp(seed, how, impl):
    rng = np.random.default_rng(100 + seed)
    n, m, d = [(2, 2, 5), (1, 1, 7), (3, 2, 7), (2, 1, 9)][seed]
    delays = None if seed % 2 else tuple(sorted({0, 2, d}))
    p = additive(constant(random_problem(rng, n, m, d, 25 + 5 * seed, delays=delays)), how)
    assert chandrasekhar.applies(p) and synthesis_method(p) == "chandrasekhar"
    assert_matches_dp(method("chandrasekhar", impl)(p), p)
    assert_matches_dp(method("shifted", impl)(p), p)  # the other method on the same spec


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
@pytest.mark.parametrize("d", [1, 2, 3])
def test_chandrasekhar_is_exact_below_its_size_rule_too(d, impl):
    # the picker sends these to the shifted recursion (d m <= 1.5 n with the kernel, d m <= 4 n
    # without), the recursion is still exact
    p = additive(constant(random_problem(np.random.default_rng(d), 6, 2, d, 20)), "no matrices")
    assert not chandrasekhar.applies(p) and synthesis_method(p) == "shifted"
    assert_matches_dp(method("chandrasekhar", impl)(p), p)
    assert_matches_dp(method("shifted", impl)(p), p)


def test_chandrasekhar_needs_constant_data():
    p = additive(constant(random_problem(np.random.default_rng(5), 2, 2, 6, 12)), "no matrices")
    assert chandrasekhar.applies(p)
    for name in ("A", "w_mean", "Q", "R"):
        arr = getattr(p, name).copy()
        arr[3] *= 1.5
        assert not chandrasekhar.applies(replace(p, **{name: arr}))
        assert synthesis_method(replace(p, **{name: arr})) == "shifted"
    B = p.B.copy()
    B[1, 7] += 0.1
    assert not chandrasekhar.applies(replace(p, B=B))
    assert chandrasekhar.applies(replace(p, w_cov=2.0 * p.w_cov))  # only c reads w_cov


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
@pytest.mark.parametrize("seed", range(6))
def test_shifted_matches_the_dense_dp_time_varying(seed, impl):
    rng = np.random.default_rng(200 + seed)
    n, m, d = [(3, 2, 4), (2, 1, 6), (1, 2, 3), (4, 1, 2), (2, 3, 5), (3, 1, 1)][seed]
    delays = None if seed % 3 else (0, d)
    p = random_problem(rng, n, m, d, 20, delays=delays, affine=seed != 4)
    if seed in (1, 3):
        p = additive(p, ["no matrices", "both"][seed == 3])
        assert not shifted.multiplicative(p)
    else:
        assert shifted.multiplicative(p)
    assert synthesis_method(p) == "shifted"
    assert_matches_dp(method("shifted", impl)(p), p)


def test_shifted_in_chunks_of_steps(monkeypatch):
    p = random_problem(np.random.default_rng(7), 2, 2, 3, 30)
    whole = shifted.shifted_gains(p, compiled=False)
    monkeypatch.setattr(shifted, "CHUNK_CELLS", 1)  # one step of plant rows at a time
    g = shifted.shifted_gains(p, compiled=False)
    assert_matches_dp(g, p)
    assert rel(g.Ku, whole.Ku) == 0.0  # the same operations on the same numbers


# (implementation, seed, n, d, multiplicative noise, the period rounding settles on), found by
# running them: the two implementations round differently, so they settle differently
@pytest.mark.parametrize("impl, seed, n, d, mult, period", [
    ("numpy", 0, 1, 1, False, 1), ("numpy", 1, 2, 2, True, 1), ("numpy", 5, 3, 2, False, 1),
    ("numpy", 11, 2, 3, False, 2), ("numpy", 12, 2, 3, True, 2),
    ("kernel", 0, 1, 1, False, 1), ("kernel", 16, 2, 3, True, 1), ("kernel", 1, 2, 2, True, 2),
    ("kernel", 5, 3, 2, False, 2), ("kernel", 11, 2, 3, False, 2)])
def test_shifted_stops_at_its_fixed_point_or_2_cycle(monkeypatch, impl, seed, n, d, mult, period):
    rng = np.random.default_rng(seed)
    p = constant(random_problem(rng, n, 1, d, 400 if seed > 10 else 300), shrink=0.4)
    if not mult:
        p = additive(p, "no matrices")
    seen = []
    repeat = shifted._repeat
    monkeypatch.setattr(shifted, "_repeat", lambda k, P, *a: seen.append((k, P)) or repeat(k, P, *a))
    g = method("shifted", impl)(p)
    assert len(seen) == 1 and seen[0][1] == period and seen[0][0] > 10
    assert_matches_dp(g, p)


def test_multiplicative_noise_is_seen_step_by_step():
    p = random_problem(np.random.default_rng(3), 2, 1, 2, 6)
    assert shifted.multiplicative(p)
    for how in ("no matrices", "no noise", "both"):
        assert not shifted.multiplicative(additive(p, how))
    q = additive(p, "no noise")
    rho = q.rho.copy()
    rho[4, 0] = 0.1  # rho alone, with Abar nonzero at that step, enters (S1)
    assert shifted.multiplicative(replace(q, rho=rho))
    assert_matches_dp(synthesize(replace(q, rho=rho)), replace(q, rho=rho))


@dataclasses.dataclass(frozen=True)
class _WithCrossTerm(Problem):
    cross: np.ndarray | None = None  # a cost term these methods do not read


def test_a_field_the_methods_do_not_read_routes_to_the_coupled_recursion():
    p = random_problem(np.random.default_rng(4), 2, 1, 3, 10)
    fields = {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}
    assert synthesis_method(_WithCrossTerm(**fields)) == "shifted"
    assert synthesis_method(_WithCrossTerm(**fields, cross=np.zeros((11, 2, 1)))) == "shifted"
    assert synthesis_method(_WithCrossTerm(**fields, cross=np.ones((11, 2, 1)))) == "coupled"
    ti = additive(constant(random_problem(np.random.default_rng(4), 2, 2, 6, 10)), "no matrices")
    fields = {f.name: getattr(ti, f.name) for f in dataclasses.fields(ti)}
    assert synthesis_method(_WithCrossTerm(**fields)) == "chandrasekhar"
    assert synthesis_method(_WithCrossTerm(**fields, cross=np.ones((11, 2, 2)))) == "coupled"


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
@pytest.mark.parametrize("kind", ["chandrasekhar", "shifted"])
def test_omega_not_positive_definite_is_reported_by_the_coupled_recursion(kind, impl):
    rng = np.random.default_rng(6)
    p = random_problem(rng, 2, 2, 6, 10)
    if kind == "chandrasekhar":
        p = additive(constant(p), "no matrices")
    R = p.R.copy()
    R[:] = -50.0 * np.eye(2)  # constant, so the Chandrasekhar class keeps it
    q = replace(p, R=R)
    assert synthesis_method(q) == kind
    with pytest.raises(shifted.ShiftedFailed, match="Omega at k = 10"):
        method(kind, impl)(q)
    with pytest.raises(SynthesisError) as info:
        synthesize(q)
    assert "Omega_10 is not positive definite" in str(info.value)


def test_the_size_rule_follows_the_implementation(monkeypatch):
    p = additive(constant(random_problem(np.random.default_rng(8), 6, 2, 6, 20)), "no matrices")
    monkeypatch.setenv("TVLQG_NO_KERNEL", "1")
    assert synthesis_method(p) == "shifted"  # numpy: d m = 12 <= 4 n
    monkeypatch.delenv("TVLQG_NO_KERNEL")
    if kernel.library() is None:
        pytest.skip("no compiled kernel")
    assert synthesis_method(p) == "chandrasekhar"  # kernel: d m = 12 > 1.5 n
    assert chandrasekhar.wide(6, 2, 5) and not chandrasekhar.wide(6, 2, 4)


def test_the_work_models_count_the_products():
    # multiply-adds of the two products that dominate, at a size where they dominate
    macs, nbytes = shifted.step_work(6, 2, 200, False)
    nu = 7 + 201 * 2
    assert 7 * nu * nu <= macs <= 1.5 * 7 * nu * nu + 2 * (nu - 2) ** 2 and nbytes > 8 * nu * nu
    macs, _ = chandrasekhar.step_work(6, 2, 200)
    assert macs < shifted.step_work(6, 2, 200, False)[0] / 10  # linear in d, not quadratic


@pytest.mark.parametrize("impl", IMPLEMENTATIONS)
@pytest.mark.parametrize("seed, scale", [(2, 1.2), (5, 1.5)])
def test_both_recursions_stay_exact_over_a_long_horizon_of_an_unstable_plant(seed, scale, impl):
    # open-loop spectral radius 3.0 and 1.5, 300 steps: the increments of the Chandrasekhar
    # recursion grow before the closed loop settles, the shifted recursion's value matrix too
    p = additive(constant(random_problem(np.random.default_rng(seed), 2, 1, 10, 300,
                                         scale=scale)), "no matrices")
    assert np.max(np.abs(np.linalg.eigvals(p.A[0]))) > 1.4
    assert_matches_dp(method("chandrasekhar", impl)(p), p)
    assert_matches_dp(method("shifted", impl)(p), p)


def test_names_keep_the_fast_methods_and_a_cross_term_routes_to_the_coupled_recursion():
    """State, input and output names are labels (the law does not read them); a cost cross
    term N is a field these recursions do not read, so it goes to the coupled recursion."""
    from dataclasses import replace as _replace

    from tvlqg.design.state_feedback import synthesis_method

    rng = np.random.default_rng(0)
    p = tvlqg.make_problem(A=0.9 * np.eye(2), B={0: rng.normal(size=(2, 1)),
                                                 3: rng.normal(size=(2, 1)),
                                                 7: rng.normal(size=(2, 1))},
                           Q=np.eye(2), R=1.0, horizon=40, x0=[1.0, 0.0])
    base = synthesis_method(p)
    assert base in ("chandrasekhar", "shifted")
    named = _replace(p, state_names=("pos", "vel"), input_names=("force",))
    assert synthesis_method(named) == base
    crossed = _replace(p, N=np.full((p.steps, 2, 1), 0.1))
    assert synthesis_method(crossed) == "coupled"
