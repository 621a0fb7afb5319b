"""The tests, organised like the code.

``unit/<package>``: one package at a time; ``equivalence``: compiled vs
interpreted on the same source, integer vs float reference; ``integration``:
the nodes and the SIL through real frames on a python-can virtual bus;
``system``: whole commands, golden logs, real-time and packaging; ``meta``:
the code base itself (layers, lint).  Shared hypothesis strategies are in
:mod:`tests.strategies`.
"""

from pathlib import Path

#: the repository root and the tests' data folder
ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
