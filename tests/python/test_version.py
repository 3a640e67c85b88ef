"""The version is written once, in Cargo.toml: the extension reports it
(``env!("CARGO_PKG_VERSION")``), maturin gives it to the distribution's metadata,
and CITATION.cff cites the same release."""

import sys
from importlib.metadata import version
from pathlib import Path

import smpc_rs as sr
from smpc_rs import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]


def cargo_version():
    with open(ROOT / "Cargo.toml", "rb") as f:
        return tomllib.load(f)["package"]["version"]


def test_version_is_cargo_toml_s():
    want = cargo_version()
    assert sr.__version__ == _core.__version__ == want
    # maturin writes the same version into the metadata (PEP 440 spelling; a plain
    # release such as 0.1.0 is spelt the same).
    assert version("smpc_rs") == want


def test_citation_cites_this_version():
    # Top-level keys of CITATION.cff (YAML), read without a YAML parser.
    text = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    top = dict(line.split(": ", 1) for line in text.splitlines() if line[:1].isalpha() and ": " in line)
    assert top["version"].strip('"') == cargo_version()
    assert top["license"] == "MIT"
    assert "Sliding-mode prediction tracking control for discrete-time uncertain nonlinear" in text
    assert 'journal: "Control Theory & Applications"' in text and "volume: 29" in text and "issue: 12" in text


def test_license_is_the_metadata_s():
    assert (ROOT / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")
    with open(ROOT / "Cargo.toml", "rb") as f:
        assert tomllib.load(f)["package"]["license"] == "MIT"
