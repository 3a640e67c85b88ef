import os
import sys
from pathlib import Path

# The oracle module lives beside the tests.
sys.path.insert(0, str(Path(__file__).parent))
# Pictures are drawn headless (Agg); pyplot figures opened by the tests are closed after each.
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
