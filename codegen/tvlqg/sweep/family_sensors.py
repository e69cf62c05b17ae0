"""`tvlqg generate / verify SPEC --family` of a spec with [[sensors]]: every point of its
``[sweep]`` designed as `tvlqg generate` designs it alone (its schedule, estimator and law:
:func:`tvlqg.cases.sensors.finite_build`), the tables as one family (:mod:`tvlqg.c.lqg_family`),
the replay with selects on the host or under QEMU (:mod:`tvlqg.verify.lqg_family`). The points
are validated as a family first (:func:`tvlqg.sweep.family.family_points`, which calls
:func:`check_sensors_family`).
"""

from __future__ import annotations

import sys

from tvlqg.c.lqg_family import GeneratedLqgFamily, render_lqg_family
from tvlqg.cases.base import Options
from tvlqg.cases.sensors import finite_build
from tvlqg.common.errors import SpecError
from tvlqg.common.names import check_prefix
from tvlqg.spec.document import SpecDocument
from tvlqg.sweep.points import Sweep, describe
from tvlqg.targets.lqg_replay import replay_family_on_target
from tvlqg.verify.harness import HostRunner
from tvlqg.verify.lqg_family import LqgFamilyReport, family_report, family_script, replay_family

FAMILY_PAST = ("error", "hold")  # the finite tables' own policies (no hand-over: "stationary")


def check_sensors_family(doc: SpecDocument, options: dict, opts: Options) -> None:
    """Refuse what a sensors family is not built for (before any design): an infinite
    horizon, the past-horizon policy "stationary", --schedule FILE."""
    if doc.sensing.plant.infinite:
        raise SpecError("horizon", "--family with [[sensors]] builds finite-horizon families "
                                   "(a member's periodic tables have their own period); give a "
                                   "finite horizon or generate each point alone")
    past = options.get("past_horizon") or "error"
    if past not in FAMILY_PAST:
        raise SpecError("--past-horizon", f"a family with [[sensors]] takes "
                                          f"{' or '.join(FAMILY_PAST)}, not {past!r} (each "
                                          "member would hand over to its own periodic tables)")
    if opts.schedule_file is not None:
        raise SpecError("--schedule", "a family designs every point's schedule itself; leave "
                                      "--schedule out with --family")


def build_sensors_family(sweep: Sweep, docs: list[SpecDocument], opts: Options,
                         replay: bool = False) -> GeneratedLqgFamily:
    """The family of the validated points ``docs`` (``replay``: with the replay driver)."""
    tables, prefixes = [], []
    for i, doc in enumerate(docs):
        print(f"family: designing {describe(sweep, i)}", file=sys.stderr, flush=True)
        _, tab, prefix = finite_build(doc, opts)
        tables.append(tab)
        prefixes.append(prefix)
    prefix = check_prefix(prefixes[0], "--prefix" if opts.prefix is not None else "name")
    return render_lqg_family(tables, prefix=prefix, spec_name=docs[0].sensing.plant.name,
                             member_hashes=[doc.spec_hash for doc in docs],
                             describe=[describe(sweep, i) for i in range(len(docs))],
                             replay=replay, sample_period=docs[0].sensing.plant.dt)


def sensors_family_lines(gen: GeneratedLqgFamily, output) -> list[str]:
    t, p = gen.tables, gen.prefix
    return [f"wrote {len(gen.files)} files to {output}: scheduled LQG family {p} "
            f"({len(gen.members)} members, n={t.n}, m={t.m}, d={t.d}, {t.sensors} sensors, "
            f"steps={t.steps}, {t.scalar}, {t.mode} estimator, past horizon {t.past_horizon}; "
            f"{p}_select(&s, index) switches members)",
            f"flash: {gen.stored_bytes} bytes of tables of {len(gen.members)} members (alone "
            + ", ".join(str(m.table_bytes()) for m in gen.members)
            + f" = {gen.table_bytes()}; the tables equal in several members stored once)"]


def verify_sensors_family(gen: GeneratedLqgFamily, opts: Options) -> LqgFamilyReport:
    """The replay of :func:`tvlqg.verify.lqg_family.family_script` on the host compiler
    ``opts.cc`` or, with ``opts.runner`` (``--target``), under QEMU (no applied and tracked
    inputs there: the firmware's row format)."""
    on_target = opts.runner is not None
    cmds = family_script(list(gen.members), opts.seed, outside=not on_target)
    t = gen.tables
    what = f"family {gen.prefix} ({t.scalar}, {t.mode} estimator, {len(gen.members)} members)"
    if on_target:
        print(f"building {what} for {opts.runner.target.name} and replaying under QEMU",
              file=sys.stderr, flush=True)
        rep = replay_family_on_target(gen, cmds, opts.runner.target)
    else:
        print(f"compiling {what} with {opts.cc} and replaying", file=sys.stderr, flush=True)
        rep = replay_family(gen, cmds, HostRunner(opts.cc))
    return family_report(rep, gen, cmds)
