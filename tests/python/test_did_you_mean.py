"""Every refusal of a misspelt name on the Python side ends with the closest names allowed
(issue #23, "did you mean"): plant parameters, controller parameters, sweep grid keys,
tune space keys and objectives, metrics, the TOML files' keys, sections and kinds, and the
command line's commands. One helper (``_args.did_you_mean``) makes the suffix."""

import subprocess
import sys

import pytest

import smpc_rs as sr
from smpc_rs._args import did_you_mean
from smpc_rs.apps.cli import build_parser
from smpc_rs.apps.config import ConfigError, load_sweep, load_tune

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5], gamma=0.2, sigma=0.5)


def test_the_suffix_names_the_closest_names():
    assert did_you_mean("gama", ["lam", "gamma", "weight"]) == "; did you mean 'gamma'?"
    assert did_you_mean("k", ["ts", "T", "K", "alpha"]) == "; did you mean 'K'?", "case ignored"
    assert did_you_mean("rms_eror", ["rms_error", "max_abs_error", "effort"]) == (
        "; did you mean 'rms_error' or 'max_abs_error'?"
    ), "the closest first"
    assert did_you_mean("zzz", ["rms_error", "effort"]) == "", "nothing close: nothing said"
    assert did_you_mean(3, ["a"]) == "" and did_you_mean(None, ["None"]) == "", "only a name is a misspelt name"
    assert did_you_mean("a", [f"a{i}" for i in range(9)]).count("'") == 6, "at most three"


def test_a_plant_parameter():
    with pytest.raises(sr.ArgumentTypeError, match=r"has no parameter 'k'; .*; did you mean 'K'\?$"):
        SHIP.with_params(k=0.07)


def test_a_controller_parameter():
    with pytest.raises(
        sr.ArgumentTypeError, match=r"SMPC has no parameter 'gama'; its parameters are lam, gamma,"
    ) as e:
        sr.SMPC(lam=[-0.5], gama=0.2)
    assert str(e.value).endswith("; did you mean 'gamma' or 'sigma'?")
    assert (e.value.name, e.value.value) == ("gama", 0.2) and isinstance(e.value, TypeError)
    assert sr.SMPC(lam=[-0.5], gamma=0.2).gamma == 0.2, "the names it has still pass"


@pytest.mark.parametrize(
    ("key", "meant"),
    [("gama", "'gamma' or 'sigma'"), ("plant.k", "'plant.K'"), ("uncertainty.alfa", "'uncertainty.alpha'")],
)
def test_a_sweep_grid_key(key, meant):
    with pytest.raises(sr.ParameterError, match=rf"grid key '{key}' is not .*; did you mean {meant}") as e:
        sr.sweep(SHIP, CTRL, {key: [0.1]}, 2, 10)
    assert e.value.value == key


def test_a_tune_space_key_and_objective():
    with pytest.raises(sr.ParameterError, match=r"space key 'sigam' is not .*; did you mean 'sigma' or 'gamma'\?$"):
        sr.tune(SHIP, CTRL, {"sigam": (0.1, 0.5)}, "mean:rms_error", 2, 10, trials=1)
    with pytest.raises(sr.ParameterError, match=r"got 'p95:setling_time'; did you mean 'p95:settling_time'"):
        sr.tune(SHIP, CTRL, {"sigma": (0.1, 0.5)}, "p95:setling_time", 2, 10, trials=1)
    with pytest.raises(sr.ParameterError, match=r"got 'maen:iae'; did you mean 'mean:iae'"):
        sr.tune(SHIP, CTRL, {"sigma": (0.1, 0.5)}, "maen:iae", 2, 10, trials=1)


def test_a_metric():
    mc = sr.monte_carlo(SHIP, CTRL, 10, runs=2)
    with pytest.raises(sr.UnknownKeyError, match=r"no metric 'rms_eror'; .*; did you mean 'rms_error'"):
        mc.metrics["rms_eror"]
    with pytest.raises(sr.UnknownKeyError, match=r"no summary entry 'mean_iea'; .*; did you mean 'mean_iae'"):
        mc.summary()["mean_iea"]
    with pytest.raises(sr.UnknownKeyError, match=r"no metric 'overshot'; .*; did you mean 'overshoot'\?$"):
        sr.simulate(SHIP, CTRL, 10).metrics()["overshot"]
    with pytest.raises(sr.ParameterError, match=r"got 'efort'; did you mean 'effort'\?$"):
        sr.sweep(SHIP, CTRL, {"gamma": [0.1, 0.2]}, 2, 10).lowest("efort")
    with pytest.raises(sr.ParameterError, match=r"metrics must be one of .*, got 'tv'; did you mean 'tv_u'\?$"):
        mc.plot(metrics=["tv"])


def write(tmp_path, text):
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


GOOD = """plant = "ShipCourse"
[controller]
lam = [-0.5]
[study]
steps = 20
runs = 2
[grid]
gamma = [0.1, 0.2]
"""


@pytest.mark.parametrize(
    ("old", "new", "meant"),
    [
        ("[study]\n", "[studdy]\n", "'study'"),  # a section
        ("runs = 2", "run = 2", "'runs'"),  # a key of a section
        ('plant = "ShipCourse"', 'plant = "ShipCoarse"', "'ShipCourse'"),  # the plant's class
        ("gamma = [0.1, 0.2]", "gamma = [0.1, 0.2]\n[[disturbance]]\nkind = 'Gausian'\nstd = 0.1", "'Gaussian'"),
        ("gamma = [0.1, 0.2]", "gamma = [0.1, 0.2]\n[uncertainty]\nK = { unifrom = 0.1 }", "'uniform'"),
    ],
)
def test_a_toml_name(tmp_path, old, new, meant):
    assert GOOD.count(old) == 1
    path = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises((ConfigError, sr.SmpcError), match=rf"did you mean {meant}"):
        load_sweep(path)
    load_sweep(write(tmp_path, GOOD))  # the file as it should be is fine


def test_a_toml_grid_key_and_sampler(tmp_path):
    with pytest.raises(sr.SmpcError, match=r"did you mean 'gamma'"):
        load_sweep(write(tmp_path, GOOD.replace("gamma = [0.1, 0.2]", "gamm = [0.1, 0.2]")))
    tune = GOOD.replace("[grid]\ngamma = [0.1, 0.2]\n", "[tune]\nobjective = 'mean:rms_error'\nsampler = 'tpf'\n")
    with pytest.raises(ConfigError, match=r"sampler must be one of tpe, .*, got 'tpf'; did you mean 'tpe'\?$"):
        load_tune(write(tmp_path, tune + "[tune.space]\nsigma = { uniform = [0.0, 0.5] }\n"))


def test_a_command_and_a_choice(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["stability-mapp", "--out", "x.png"])
    assert e.value.code == 2
    assert capsys.readouterr().err.rstrip().endswith("did you mean 'stability-map'?")
    proc = subprocess.run(
        [sys.executable, "-m", "smpc_rs.apps.cli", "reproduc", "--out", "x"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "invalid choice: 'reproduc'" in proc.stderr
    assert proc.stderr.rstrip().endswith("; did you mean 'reproduce'?")
