import os
import sys
from pathlib import Path

# The oracle module lives beside the tests.
sys.path.insert(0, str(Path(__file__).parent))
# Figures render off-screen (README examples call plt.show()); pyplot figures opened by a test
# are closed after it.
os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
