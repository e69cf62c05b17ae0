import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

# helper modules of the test suite (reference solver, problem factory) import as top-level names
sys.path.insert(0, str(Path(__file__).resolve().parent))

from cli_runner import run_cli  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# the processes the tests start (python -m tvlqg, install and plot checks) cache their bytecode
# in one folder of this run instead of compiling tvlqg anew each time where the environment says
# PYTHONDONTWRITEBYTECODE (0.2 s CPU a process); the checkout gets no __pycache__
if os.environ.pop("PYTHONDONTWRITEBYTECODE", None) and "PYTHONPYCACHEPREFIX" not in os.environ:
    _pycache = tempfile.mkdtemp(prefix="tvlqg-tests-pycache-")
    os.environ["PYTHONPYCACHEPREFIX"] = _pycache
    atexit.register(shutil.rmtree, _pycache, True)


@pytest.fixture(scope="session")
def generated(tmp_path_factory):
    """``generated("auv_surfacing.toml", "--scalar", "float")``: the folder ``tvlqg generate``
    writes for that example and options, made once per session (a schedule example's search
    takes seconds). Shared: read it, copy it, never change it."""
    folders: dict[tuple[str, ...], Path] = {}

    def get(spec, *options) -> Path:
        key = (str(spec), *map(str, options))
        if key not in folders:
            out = tmp_path_factory.mktemp("generated") / Path(spec).stem
            r = run_cli("generate", EXAMPLES / spec, "-o", out, "-q", *options)
            assert r.returncode == 0, r.stderr
            folders[key] = out
        return folders[key]

    return get


@pytest.fixture(scope="session")
def solved():
    """``solved(path)``: the schedule spec at ``path`` loaded and its schedule searched with
    the default options, once per session: (document, solution). Shared: never change them."""
    from tvlqg.schedule.solve import solve
    from tvlqg.schedule.spec import load_schedule_spec

    found: dict[str, tuple] = {}

    def get(path):
        if str(path) not in found:
            doc = load_schedule_spec(path)
            found[str(path)] = (doc, solve(doc.problem))
        return found[str(path)]

    return get
