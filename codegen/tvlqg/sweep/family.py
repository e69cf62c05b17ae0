"""`tvlqg generate SPEC --family` and `tvlqg verify SPEC --family`: the points of a spec's
``[sweep]`` table (:mod:`tvlqg.sweep.points`) as one C controller family: a member per point,
one runtime, ``<prefix>_select`` at run time; state feedback here (:mod:`tvlqg.c.family`), a
spec with [[sensors]] in :mod:`tvlqg.sweep.family_sensors` (:mod:`tvlqg.c.lqg_family`).

The members share what the ring and the step counter mean: n, m, d, the horizon, the scalar,
the past-horizon policy and the fallback (with sensors also what the estimate means: the
sensors and their rows, the information pattern); a point that differs is refused before any
design, naming the swept field that changes it.
"""
from __future__ import annotations

import copy


from tvlqg.c.family import GeneratedFamily, render_family
from tvlqg.c.lqg_family import GeneratedLqgFamily
from tvlqg.cases.base import Options, codegen_options
from tvlqg.cases.state_feedback import options_and_gains
from tvlqg.common.errors import SpecError
from tvlqg.common.names import check_prefix, default_prefix
from tvlqg.common.outputs import write_tree_atomic
from tvlqg.spec.case import SENSORS, STATE_FEEDBACK, case_name
from tvlqg.spec.document import (SpecDocument, as_spec_path, load_spec_document, read_document,
                                 spec_hash)
from tvlqg.sweep.family_sensors import (build_sensors_family, check_sensors_family,
                                        sensors_family_lines, verify_sensors_family)
from tvlqg.sweep.points import SWEEP, Sweep, describe, read_sweep, set_field, validate_points
from tvlqg.tables.controller import build_tables
from tvlqg.tables.fixed import is_fixed
from tvlqg.verify.controller import check_replay
from tvlqg.verify.family import FamilyVerifyReport, verify_family
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg_family import LqgFamilyReport

FAMILY = "--family"
# what the members share, (the name in a message, its value in a member)
SHARED = (
    ("n (states)", lambda doc, o: doc.problem.n),
    ("m (inputs)", lambda doc, o: doc.problem.m),
    ("d (the largest input delay)", lambda doc, o: doc.problem.d),
    ("the horizon", lambda doc, o: "infinite" if doc.problem.infinite else doc.problem.horizon),
    ("the scalar", lambda doc, o: o["scalar"]),
    ("the past-horizon policy",
     lambda doc, o: "stationary" if doc.problem.infinite else o["past_horizon"]),
    ("the fallback (actuator.on_error)", lambda doc, o: doc.actuator.on_error),
)
# and, with [[sensors]], what the estimate and the sensor masks mean (the estimator mode is the
# command line's --estimator: one for every member)
SENSORS_SHARED = SHARED + (
    ("the sensors (name, rows)",
     lambda doc, o: tuple((s.name, int(s.C.shape[0])) for s in doc.sensing.sensors)),
    ("the information pattern", lambda doc, o: doc.sensing.information),
)
SHARED_TEXT = ("n, m, d, the horizon, the scalar, the past-horizon policy and the fallback (the "
               "ring and the step counter carry over a switch)")
SENSORS_SHARED_TEXT = ("n, m, d, the sensors and their rows, the horizon, the scalar, the "
                       "information pattern, the past-horizon policy and the fallback (the "
                       "estimate, the ring and the step counter carry over a switch)")


def family_points(spec_path, opts: Options) -> tuple[Sweep, list[SpecDocument], list[dict]]:
    """The sweep, every point's document and its codegen options, validated as a family."""
    path = as_spec_path(spec_path)
    doc = read_document(path)
    if SWEEP not in doc:
        raise SpecError(FAMILY, "takes a spec with a [sweep] table (one member per point); "
                                "this spec has none: generate it without --family")
    case = case_name(doc)
    if case not in (STATE_FEEDBACK, SENSORS):
        raise SpecError(FAMILY, "builds families of state-feedback controllers and of specs "
                                "with several [[sensors]] or delays (the sensors runtime), not "
                                f"of the {case} case; generate each point of this spec alone")
    sensing = case == SENSORS
    if opts.step != "generic":
        raise SpecError("--step", f"a family has the generic step only (one runtime step for "
                                  f"every member), not {opts.step}; leave --step out or give "
                                  "--step generic")
    sweep = read_sweep(doc)
    points = validate_points(path, doc, sweep)
    docs = [sdoc for _, sdoc in points]
    if docs[0].tracking is not None:
        raise SpecError(FAMILY, "a spec with [tracking] is not built as a family in this version")
    options = [codegen_options(d, opts) for d in docs]
    if is_fixed(options[0]["scalar"]):
        raise SpecError("--scalar", f"a family is float or double (one runtime for every "
                                    f"member), not {options[0]['scalar']}")
    shared, text = (SENSORS_SHARED, SENSORS_SHARED_TEXT) if sensing else (SHARED, SHARED_TEXT)
    for what, value in shared:
        first = value(docs[0], options[0])
        for i, (d, o) in enumerate(zip(docs, options)):
            if value(d, o) != first:
                field = _culprit(path, points[0][0], sweep, i, value, first, opts)
                raise SpecError(f"sweep.values.{field}",
                                f"{FAMILY}: {describe(sweep, i)} has {what} {value(d, o)!r}, "
                                f"point 0 has {first!r}; the members of a family share "
                                f"{text}")
    if sensing:
        check_sensors_family(docs[0], options[0], opts)
    return sweep, docs, options


def _culprit(path, doc0: dict, sweep: Sweep, i: int, value, first, opts: Options) -> str:
    """The swept field that makes point ``i`` differ from point 0 in ``value``: the first one
    that, set alone on point 0, changes it (else the first field whose value differs)."""
    differing = [(f, b) for f, a, b in zip(sweep.fields, sweep.points[0], sweep.points[i])
                 if a != b]
    for field, v in differing:
        trial = copy.deepcopy(doc0)
        set_field(trial, field, copy.deepcopy(v))
        try:
            d = load_spec_document(path, allow_sensor=True, allow_schedule=True, document=trial)
        except SpecError:
            continue
        if value(d, codegen_options(d, opts)) != first:
            return field
    return (differing or [(sweep.fields[0], None)])[0][0]


def _designs(docs: list[SpecDocument], opts: Options):
    """(problem, gains, tables in the build scalar, tables in double, spec hash) per member."""
    out = []
    for d in docs:
        options, gains = options_and_gains(d, opts)
        tab = build_tables(d.problem, gains, options["scalar"], options["past_horizon"],
                           d.actuator)
        t64 = build_tables(d.problem, gains, "double", tab.past_horizon, d.actuator)
        out.append((d.problem, gains, tab, t64,
                    spec_hash(d.problem, options, actuator=d.actuator)))
    return out


def build_family(spec_path, opts: Options):
    """(the generated family, the members' designs) of the state-feedback spec at
    ``spec_path``."""
    return _build_state(*family_points(spec_path, opts)[:2], opts)


def _build_state(sweep: Sweep, docs: list[SpecDocument], opts: Options):
    designs = _designs(docs, opts)
    name = docs[0].problem.name
    prefix = (check_prefix(default_prefix(name), "name") if opts.prefix is None
              else check_prefix(opts.prefix, "--prefix"))
    gen = render_family([tab for _, _, tab, _, _ in designs], prefix=prefix, spec_name=name,
                        member_hashes=[h for *_, h in designs],
                        describe=[describe(sweep, i) for i in range(len(docs))])
    return gen, designs, docs


def generate_family(spec_path, out_dir, opts: Options) -> GeneratedFamily | GeneratedLqgFamily:
    """``tvlqg generate SPEC --family -o DIR``: the family's files, written atomically."""
    sweep, docs, _ = family_points(spec_path, opts)
    if docs[0].sensing is not None:
        gen = build_sensors_family(sweep, docs, opts)
    else:
        gen = _build_state(sweep, docs, opts)[0]
    if out_dir is not None:
        write_tree_atomic(gen.files, out_dir, force=opts.force, spec_hash=gen.spec_hash)
    return gen


def generated_lines(gen: GeneratedFamily | GeneratedLqgFamily, output) -> list[str]:
    if isinstance(gen, GeneratedLqgFamily):
        return sensors_family_lines(gen, output)
    t, p = gen.tables, gen.source.prefix
    return [f"wrote {len(gen.files)} files to {output}: controller family {p} "
            f"({len(gen.members)} members, n={t.n}, m={t.m}, d={t.d}, steps={t.steps}, "
            f"{t.scalar}, past horizon {t.past_horizon}, generic step; "
            f"{p}_select(&ctrl, index) switches members)", *gen.memory.lines(p)]


def verify_spec_family(spec_path, opts: Options) -> FamilyVerifyReport | LqgFamilyReport:
    """``tvlqg verify SPEC --family``: the family built, replayed with switches, compared."""
    sweep, docs, _ = family_points(spec_path, opts)
    if docs[0].sensing is not None:
        return verify_sensors_family(build_sensors_family(sweep, docs, opts, replay=True), opts)
    gen, designs, docs = _build_state(sweep, docs, opts)
    problem, gains = designs[0][0], designs[0][1]
    check_replay(problem, opts.steps, opts.paths)
    return verify_family(gen, problem, gains, [t64 for _, _, _, t64, _ in designs],
                         runner=opts.runner or HostRunner(opts.cc), steps=opts.steps, paths=opts.paths, seed=opts.seed,
                         actuator=docs[0].actuator)


def verified_lines(report: FamilyVerifyReport | LqgFamilyReport) -> list[str]:
    if isinstance(report, LqgFamilyReport):
        return report.lines()
    return [*report.generated.memory.lines(report.prefix), *report.lines()]
