import os
import sys
from pathlib import Path

# The oracle module lives beside the tests.
sys.path.insert(0, str(Path(__file__).parent))

# Figures render off-screen (README examples call plt.show()).
os.environ.setdefault("MPLBACKEND", "Agg")
