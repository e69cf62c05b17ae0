import sys
from pathlib import Path

# helper modules of the test suite (reference solver, problem factory) import as top-level names
sys.path.insert(0, str(Path(__file__).resolve().parent))
