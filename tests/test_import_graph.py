"""The package's import graph, read from the source with ``ast``: no cycles, and no imports
inside functions except the few listed here, each with its reason (issue 10); and what the
light commands import (``tvlqg --help``, ``--version``, a refused spec), read from ``sys.modules``
of a fresh interpreter.

An import inside a function hides a cycle from the reader and from this test; the only ones
allowed are for optional or heavy dependencies a command may never need.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "codegen" / "tvlqg"

# (module, imported module) -> why it is imported inside a function
SCIPY_LINALG = "scipy.linalg costs 0.3 s of start-up; only a design needs it, not --help or a refused spec"
CASE_MODULE = ("a case's module brings the design, C, verify and target layers: imported when a "
               "command first needs a case, not for --help")
ALLOWED_INNER = {
    ("tvlqg.evaluate.figure_io", "matplotlib.figure"): "matplotlib is heavy and only the plots need it",
    ("tvlqg.evaluate.figure_io", "matplotlib"): "matplotlib is heavy and only the plots need it",
    ("tvlqg", "importlib"): "the lazy top-level API (PEP 562) keeps `tvlqg --version` light",
    ("tvlqg.evaluate.heavy_tail", "scipy.stats"): "scipy.stats costs 0.8 s of start-up; only the "
                                                  "median's interval of a Monte Carlo table needs it",
    ("tvlqg.c.render", "jinja2"): "only rendering C needs Jinja2, not --help or a refused spec",
    ("tvlqg.tables.lqg", "scipy.stats"): "scipy.stats costs 0.8 s of start-up; only a sensor "
                                         "with a gate needs its chi-square quantile",
    ("tvlqg.cli.sweep", "tvlqg.sweep.engines"): "the sweep's engines bring the designs of every "
                                                "case: imported when a sweep runs, not for --help",
    ("tvlqg.cli.sweep", "tvlqg.sweep.output"): "the sweep's outputs bring the plots: imported "
                                               "when a sweep runs, not for --help",
    ("tvlqg.cli.generate", "tvlqg.sweep.family"): "a family brings the design and C layers: "
                                                  "imported when --family is given, not for --help",
    ("tvlqg.cli.verify", "tvlqg.sweep.family"): "a family brings the design, C and verify layers: "
                                                "imported when --family is given, not for --help",
    ("tvlqg.sweep.engines", "distributed"): "Dask is optional (the sweep extra) and only a "
                                            "sweep on a cluster needs it",
    ("tvlqg.sweep.output", "pyarrow"): "pyarrow is optional (the sweep extra) and only the "
                                       "sweep's Parquet table needs it",
    ("tvlqg.sweep.output", "pyarrow.parquet"): "pyarrow is optional (the sweep extra) and only "
                                               "the sweep's Parquet table needs it",
    ("tvlqg.design.riccati", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.design.lifting", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.design.shifted", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.design.chandrasekhar", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.design.stationary", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.design.theorem3", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.design.margins", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.schedule.riccati", "scipy.linalg"): SCIPY_LINALG,
    ("tvlqg.spec.continuous_table", "tvlqg.spec.continuous"): "c2d needs scipy.linalg (0.3 s); "
                                                              "only a continuous plant needs it",
    ("tvlqg.cases", "tvlqg.cases.output_feedback"): CASE_MODULE,
    ("tvlqg.cases", "tvlqg.cases.schedule"): CASE_MODULE,
    ("tvlqg.cases", "tvlqg.cases.sensors"): CASE_MODULE,
    ("tvlqg.cases", "tvlqg.cases.state_feedback"): CASE_MODULE,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imported(node: ast.AST, name: str, is_package: bool) -> list[str]:
    """The absolute module names an Import/ImportFrom node of module ``name`` refers to."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = name.split(".") if is_package else name.split(".")[:-1]
    if node.level:
        base = base[:len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module
    return [target] + [f"{target}.{a.name}" for a in node.names]


def scan() -> tuple[dict[str, set[str]], list[tuple[str, int, str]]]:
    """(module -> the package modules it imports, [(module, line, imported) inside functions])."""
    mods = modules()
    graph, inner = {}, []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        deps: set[str] = set()

        def visit(node: ast.AST, in_function: bool) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.Import, ast.ImportFrom)):
                    targets = imported(child, name, path.name == "__init__.py")
                    deps.update(t for t in targets if t in mods and t != name)
                    if in_function:
                        inner.append((name, child.lineno, targets[0]))
                visit(child, in_function or isinstance(
                    child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

        visit(tree, False)
        graph[name] = deps
    return graph, inner


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return out


def test_the_scan_sees_the_package():
    graph, _ = scan()
    assert "tvlqg.cli" in graph and "tvlqg.cases" in graph
    assert "tvlqg.cases.state_feedback" in graph["tvlqg.cases"]


def test_no_import_cycles():
    graph, _ = scan()
    assert cycles(graph) == []


def folder_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The import graph between the package's folders (a top-level module is its own node)."""
    def folder(name: str) -> str:
        parts = name.split(".")
        return parts[1] if len(parts) > 2 or (PACKAGE / parts[-1]).is_dir() else name
    out: dict[str, set[str]] = {}
    for name, deps in graph.items():
        out.setdefault(folder(name), set()).update(folder(d) for d in deps)
    for name, deps in out.items():
        deps.discard(name)
    return out


def test_folders_depend_one_way():
    """Layers import downward only: no two folders import each other, even through others."""
    graph, _ = scan()
    assert cycles(folder_graph(graph)) == []


LAYERS = ["cli", "sweep", "api", "tools", "cases", "targets", "verify", "c", "tables", "evaluate", "schedule",
          "design", "spec", "common"]  # top to bottom, as in docs/architecture.md


def test_every_folder_imports_only_the_layers_below_it():
    graph, _ = scan()
    folders = folder_graph(graph)
    assert sorted(f for f in folders if "." not in f and f != "tvlqg") == sorted(LAYERS)
    upward = [f"{a} -> {b}" for a in LAYERS for b in sorted(folders[a])
              if b in LAYERS and LAYERS.index(b) < LAYERS.index(a)]
    assert upward == []


def test_no_cycle_hidden_by_an_import_inside_a_function():
    graph, inner = scan()
    mods = modules()
    for name, _, target in inner:  # count the allowed ones as module-level too
        if target in mods:
            graph[name].add(target)
    assert cycles(graph) == []


def test_imports_inside_functions_only_for_optional_heavy_dependencies():
    _, inner = scan()
    unexpected = [f"{name}:{line} imports {target}" for name, line, target in inner
                  if (name, target) not in ALLOWED_INNER]
    assert unexpected == []


def test_the_allow_list_has_no_stale_entries():
    _, inner = scan()
    seen = {(name, target) for name, _, target in inner}
    assert sorted(set(ALLOWED_INNER) - seen) == []
    assert all(reason for reason in ALLOWED_INNER.values())


def test_the_commands_do_not_branch_on_the_case():
    """The cases differ behind tvlqg.cases (one Case per case, one registry): the command
    modules and the layers below never test which case a spec is."""
    markers = ("hasattr(", ".sensor is None", ".sensor is not None", "load_if_schedule",
               "is_schedule_document", '"sensor" in', '"schedule" in')
    found = [f"{name}: {marker}" for name, path in modules().items()
             if name.startswith(("tvlqg.cli", "tvlqg.cases.", "tvlqg.c.", "tvlqg.verify."))
             for marker in markers if marker in path.read_text()]
    assert found == []


def test_the_checker_finds_a_cycle_and_an_inner_import():
    """The test would fail on the issue's cycles: a two-module loop is found."""
    assert cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    tree = ast.parse("def f():\n    from tvlqg.spec.document import read_document\n")
    node = tree.body[0].body[0]
    assert imported(node, "tvlqg.x", False)[0] == "tvlqg.spec.document"


# third-party modules that cost start-up (scipy.stats 0.8 s, scipy.linalg 0.3 s) and that no
# light command needs
HEAVY = ("scipy", "matplotlib", "jinja2", "control", "jsonschema")
CASE_MODULES = ("tvlqg.cases.state_feedback", "tvlqg.cases.output_feedback", "tvlqg.cases.schedule",
                "tvlqg.cases.sensors")

MODULES_AFTER = """
import contextlib, io, json, sys
import tvlqg.cli
argv = json.loads(sys.argv[1])
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()) as err:
    status = tvlqg.cli.main(argv) if argv is not None else None
print(json.dumps({"status": status, "stderr": err.getvalue(), "modules": sorted(sys.modules)}))
"""


def modules_after(argv: list[str] | None) -> dict:
    """``sys.modules`` of a fresh interpreter after ``import tvlqg.cli`` and ``main(argv)``
    (structure, not time: which modules a command pulls in)."""
    out = subprocess.run([sys.executable, "-c", MODULES_AFTER, json.dumps(argv)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def heavy(modules: list[str]) -> list[str]:
    return [m for m in modules if m.split(".")[0] in HEAVY]


@pytest.fixture(scope="module")
def refused_spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("refused") / "bad.toml"
    path.write_text((Path(__file__).resolve().parents[1] / "examples" / "paper_example1.toml")
                    .read_text().replace("[plant]", "[plant]\nbogus_key = 1", 1))
    return path


@pytest.mark.parametrize("argv", [None, ["--help"], ["--version"], ["synth", "--help"],
                                  ["generate", "--help"], ["schedule", "--help"]],
                         ids=["import", "help", "version", "synth-help", "generate-help",
                              "schedule-help"])
def test_the_light_commands_import_no_heavy_module_and_no_case(argv):
    run = modules_after(argv)
    assert run["status"] in (None, 0)
    assert heavy(run["modules"]) == []
    assert [m for m in CASE_MODULES if m in run["modules"]] == []


@pytest.mark.parametrize("command", ["synth", "simulate", "generate", "verify", "report"])
def test_a_refused_spec_imports_no_heavy_module(command, refused_spec, tmp_path):
    out = {"generate": ["-o", str(tmp_path / "out")], "report": ["-o", str(tmp_path / "r.html")]}
    argv = [command, str(refused_spec)] + out.get(command, [])
    run = modules_after(argv)
    assert run["status"] == 2 and "bogus_key" in run["stderr"], run["stderr"]
    assert heavy(run["modules"]) == []


def test_the_heavy_list_is_what_a_design_imports():
    """The check above would see the heavy modules: a design and its C pull in scipy and Jinja2."""
    code = ("import sys, tvlqg; d = tvlqg.synthesize(tvlqg.load_spec('examples/paper_example1.toml')); "
            "d.generate(None); print(' '.join(sorted(sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1]).stdout.split()
    assert {"scipy.linalg", "jinja2"} <= set(heavy(out))
