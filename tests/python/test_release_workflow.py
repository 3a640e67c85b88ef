"""The release workflow (.github/workflows/release.yml) builds and publishes what the
package promises: for every platform, wheels one per Python version from the oldest
`requires-python` allows (pip's choice: faster step calls than abi3, benchmarks/RESULTS.md,
"Per-call costs") and one abi3 wheel for later Pythons, installed and tested before
anything is published; publishing only from a version tag, after every build."""

import re
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
WORKFLOW = yaml.safe_load((ROOT / ".github" / "workflows" / "release.yml").read_text())
JOBS = WORKFLOW["jobs"]
BUILDS = ["linux", "macos", "windows"]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - the tests run on 3.11, the package supports 3.9
    import tomli as tomllib

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def build_steps(job):
    return [s["with"] for s in JOBS[job]["steps"] if s.get("uses", "").startswith("PyO3/maturin-action")]


def build_step(job):
    """The per-version build of a platform job."""
    (step,) = [s for s in build_steps(job) if "abi3" not in s["args"]]
    return step


def test_every_platform_builds_per_version_and_abi3_wheels_and_tests_them():
    for job in BUILDS:
        per_version, abi3 = build_steps(job)
        for step in (per_version, abi3):
            assert "--release" in step["args"] and "--out dist" in step["args"], job
            assert step["target"] == per_version["target"] and step.get("manylinux") == per_version.get("manylinux")
        assert "abi3" not in per_version["args"] and "--features abi3" in abi3["args"], job
        runs = [s.get("run", "") for s in JOBS[job]["steps"]]
        assert any("--no-index --find-links dist smpc_rs" in r and "pytest" in r for r in runs), job


def test_the_linux_interpreters_start_at_the_oldest_python_the_package_supports():
    oldest = re.fullmatch(r">=\s*3\.(\d+)", PYPROJECT["project"]["requires-python"]).group(1)
    listed = re.search(r"--interpreter ((?:3\.\d+ ?)+)", build_step("linux")["args"]).group(1).split()
    minors = [int(v.split(".")[1]) for v in listed]
    assert minors == list(range(int(oldest), int(oldest) + len(minors))), listed
    assert minors[-1] >= 13


def test_publishing_needs_every_build_and_a_version_tag():
    publish = JOBS["publish"]
    assert set(publish["needs"]) == set(BUILDS) | {"sdist"}
    assert publish["if"] == "startsWith(github.ref, 'refs/tags/v')"
    assert publish["permissions"] == {"id-token": "write"}
    # on: is read by YAML 1.1 as True
    triggers = WORKFLOW.get("on", WORKFLOW.get(True))
    assert triggers["push"] == {"tags": ["v*"]}
