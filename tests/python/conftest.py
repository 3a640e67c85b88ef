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


# The property suites (test_properties_*.py): reproducible (a fixed derandomized seed, no
# example database), no per-example deadline (a loaded CI machine is slow, not wrong).
from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "smpc",
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=list(HealthCheck),
)
settings.load_profile("smpc")

_property_tests: dict[str, set[str]] = {}
_property_passed: dict[str, set[str]] = {}


def pytest_collection_modifyitems(items):
    for item in items:
        entry = getattr(getattr(item, "obj", None), "property_entry", None)
        if entry is not None:
            _property_tests.setdefault(entry, set()).add(item.nodeid)


def pytest_runtest_logreport(report):
    if report.when == "call" and report.passed:
        for entry, ids in _property_tests.items():
            if report.nodeid in ids:
                _property_passed.setdefault(entry, set()).add(report.nodeid)


def _short_entries():
    """Entry points whose every property test ran and passed with fewer cases than required."""
    from hostile import CASES, MIN_CASES, SCALE

    need = int(MIN_CASES * min(SCALE, 1.0))
    return {
        entry: CASES[entry]
        for entry, ids in _property_tests.items()
        if _property_passed.get(entry) == ids and CASES[entry] < need
    }


def pytest_terminal_summary(terminalreporter):
    from hostile import CASES, MIN_CASES

    if not CASES:
        return
    terminalreporter.section("property suites: generated cases per entry point")
    for entry, n in sorted(CASES.items()):
        terminalreporter.write_line(f"{entry:<36} {n:>7}")
    for entry, n in _short_entries().items():
        terminalreporter.write_line(f"FAILED: {entry} ran {n} cases, fewer than {MIN_CASES}")


def pytest_sessionfinish(session, exitstatus):
    if _property_tests and _short_entries() and exitstatus == 0:
        session.exitstatus = 1
