"""Sweep grids over every kind of key, and the ``smpc-rs sweep`` command's TOML files (issue 16,
defect 9): plant-parameter grid keys give their own columns and the command writes its
outputs; ``[study] threads``/``progress`` work; every problem with a file is one line naming the
file, the key and the problem, with exit status 2."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from strategies import PLANTS, schur_lam

import smpc_rs as sr
from smpc_rs.apps.cli import entry_point, main
from smpc_rs.apps.config import ConfigError, load_sweep

SHIP = sr.models.ShipCourse()
BASE = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
ARGS = dict(runs=12, steps=200, x0=[-0.05, 0.0], disturbance=0.05, seed=2)


def test_a_plant_parameter_grid_key_is_its_uncertainty_level_in_its_own_column():
    sw = sr.sweep(SHIP, BASE, {"uncertainty.K": [0.1, 0.2]}, **ARGS)
    df = sw.to_pandas()
    assert list(df.columns[:7]) == ["point", "uncertainty.K", "run", "param_ts", "param_T", "param_K", "param_alpha"]
    for p, level in enumerate([0.1, 0.2]):
        rows = df[df.point == p]
        assert set(rows["uncertainty.K"]) == {level}
        # The drawn K: 0.063 (1 + level U(-1, 1)), as the level says.
        assert np.all(np.abs(rows["param_K"] / 0.063 - 1) <= level) and rows["param_K"].std() > 0
        direct = sr.monte_carlo(SHIP, BASE, uncertainty={"K": level}, **ARGS)
        np.testing.assert_array_equal(rows["rms_error"].to_numpy(), direct.metrics["rms_error"])
    assert list(sw.aggregate().columns[:2]) == ["point", "uncertainty.K"]


@pytest.mark.parametrize("space", ["plant", "model", "both"])
def test_plant_and_model_keys_set_the_true_plant_and_the_controllers_model(space):
    grid = {"plant.T": [100.0, 130.0]} if space == "plant" else {"model.T": [100.0, 130.0]}
    if space == "both":
        grid = {"plant.T": [100.0, 130.0], "model.T": [90.0]}
    sw = sr.sweep(SHIP, BASE, grid, **ARGS)
    assert list(sw.to_pandas().columns[: 1 + len(grid)]) == ["point", *grid]
    for point, res in zip(sw.points, sw.results):
        plant = SHIP.with_params(T=point["plant.T"]) if "plant.T" in point else SHIP
        # plant.T alone: the controller keeps the nominal model (T = 114.64)
        model = SHIP.with_params(T=point["model.T"]) if "model.T" in point else SHIP
        direct = sr.monte_carlo(plant, BASE, model=model, **ARGS)
        np.testing.assert_array_equal(res.metrics["rms_error"], direct.metrics["rms_error"])
        np.testing.assert_array_equal(res.params["T"], np.full(ARGS["runs"], plant.params["T"]))
    if space == "plant":  # not the same as moving both
        both = sr.monte_carlo(SHIP.with_params(T=130.0), BASE, **ARGS)
        assert not np.array_equal(both.metrics["rms_error"], sw.results[1].metrics["rms_error"])


@pytest.mark.parametrize("plant_name", sorted(PLANTS))
def test_a_bare_plant_parameter_is_refused_naming_the_three_keys(plant_name):
    plant = PLANTS[plant_name]()
    ctrl = sr.SMPC(lam=schur_lam(np.random.default_rng(0), plant.r - 1))
    for name in plant.params:
        if name in ctrl.params:
            continue
        with pytest.raises(sr.ParameterError) as info:
            sr.sweep(plant, ctrl, {name: [1.0]}, 1, 5)
        message = str(info.value)
        assert info.value.name == "grid" and info.value.value == name
        for key in (f"'plant.{name}'", f"'model.{name}'", f"'uncertainty.{name}'"):
            assert key in message, message
        # an unknown namespace or name: the keys there can be
        for bad in (f"plants.{name}", f"plant.{name}x", f"uncertainty_{name}"):
            with pytest.raises(sr.ParameterError, match=f"grid key '{bad}' is not a parameter of the controller"):
                sr.sweep(plant, ctrl, {bad: [1.0]}, 1, 5)


def test_a_name_of_both_controller_and_plant_is_the_controllers_unless_prefixed():
    ctrl = sr.ReachingLawSMC(lam=[-0.5], q=2.0, eps=0.01, ts=0.1, u_max=0.6, u_min=-0.6)
    sw = sr.sweep(SHIP, ctrl, {"ts": [0.1, 0.05], "uncertainty.ts": [0.0, 0.1]}, **ARGS)
    df = sw.to_pandas()
    assert list(df.columns[:4]) == ["point", "ts", "uncertainty.ts", "run"]
    for point, res in zip(sw.points, sw.results):
        law = sr.ReachingLawSMC(**{**ctrl.params, "ts": point["ts"]})
        direct = sr.monte_carlo(SHIP, law, uncertainty={"ts": point["uncertainty.ts"]}, **ARGS)
        np.testing.assert_array_equal(res.metrics["tv_u"], direct.metrics["tv_u"])
        np.testing.assert_array_equal(res.params["ts"], direct.params["ts"])
        # The plant's ts: nominal (0.1) at level 0, drawn within 10 % of it at 0.1.
        drawn = res.params["ts"]
        assert (
            np.all(drawn == 0.1)
            if point["uncertainty.ts"] == 0
            else (np.ptp(drawn) > 0 and np.all(np.abs(drawn / 0.1 - 1) <= 0.1))
        )


CONFIG = """
plant = "ShipCourse"
[controller]
lam = [-0.5]
[study]
steps = 200
runs = 6
seed = 1
x0 = [-0.05, 0.0]
{study}
[grid]
uncertainty.K = [0.1, 0.2]
sigma = [0.0, 0.5]
"""


@pytest.mark.parametrize("study, cli", [("threads = 1\nprogress = false", []), ("threads = 1", ["--threads", "2"])])
def test_the_command_writes_a_plant_parameter_grid_and_takes_threads_from_the_file(tmp_path, capsys, study, cli):
    cfg = tmp_path / "k.toml"
    cfg.write_text(CONFIG.format(study=study))
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "o" / "r"), *cli]) == 0
    assert {p.name for p in (tmp_path / "o").iterdir()} == {"r.parquet", "r_aggregate.csv", "r_aggregate.png"}
    table = pd.read_parquet(tmp_path / "o" / "r.parquet")
    assert list(table.columns[:4]) == ["point", "uncertainty.K", "sigma", "run"]
    for level in (0.1, 0.2):
        direct = sr.monte_carlo(
            SHIP, sr.SMPC(lam=[-0.5], sigma=0.5), 200, 6, x0=[-0.05, 0.0], seed=1, uncertainty={"K": level}
        )
        rows = table[(table["uncertainty.K"] == level) & (table.sigma == 0.5)]
        np.testing.assert_array_equal(rows["rms_error"].to_numpy(), direct.metrics["rms_error"])
        np.testing.assert_array_equal(rows["param_K"].to_numpy(), direct.params["K"])
    agg = pd.read_csv(tmp_path / "o" / "r_aggregate.csv")
    assert list(agg.columns[:3]) == ["point", "uncertainty.K", "sigma"] and len(agg) == 4
    assert "wrote" in capsys.readouterr().out


def test_uncertainty_distributions_in_a_grid_are_written_as_text(tmp_path):
    cfg = tmp_path / "n.toml"
    cfg.write_text(CONFIG.format(study="").replace("K = [0.1, 0.2]", "K = [{ normal = 0.05 }, 0.1]"))
    kwargs = load_sweep(cfg)
    assert kwargs["grid"]["uncertainty.K"] == [sr.uncertainty.Normal(0.05), 0.1]
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "r")]) == 0
    table = pd.read_parquet(tmp_path / "r.parquet")
    assert set(table["uncertainty.K"]) == {"Normal(0.05)", "0.1"}


GOOD = {
    "plant": 'plant = "ShipCourse"',
    "controller": "[controller]\nlam = [-0.5]",
    "study": "[study]\nsteps = 100\nruns = 2",
    "grid": "[grid]\ngamma = [0.1]",
}


def config(**sections):
    """A sweep file: ``GOOD`` with some sections replaced (``None`` drops one)."""
    parts = {**GOOD, **sections}
    return "\n".join(text for text in parts.values() if text is not None) + "\n"


# (file text or None for a missing file, the key named, the problem)
BAD_FILES = [
    (None, None, "cannot read the file: No such file or directory"),
    (
        'plant = "ShipCourse"\n[study\n',
        None,
        "not valid TOML: Expected ']' at the end of a table declaration (at line 2",
    ),
    (config(extra="[extras]\na = 1"), "extras", "unknown section 'extras'"),
    (config(plant='plant = "Boat"'), "plant", "plant must name a class of smpc_rs.models, got 'Boat'"),
    (config(study="[study]\nsteps = 100\nruns = 2\nfoo = 3"), "[study] foo", "unknown key; the keys are steps, runs,"),
    (config(controller="[controller]\nlam = [-0.5]\nfoo = 1"), "[controller] foo", "unknown key; the keys are lam,"),
    (config(extra="[plant_params]\nQ = 1"), "[plant_params] Q", "unknown key; the keys are ts, T, K, alpha"),
    (config(grid="[grid]\nQ = [1]"), "[grid] Q", "unknown key; the keys are lam, gamma,"),
    (config(extra="[uncertainty]\nQ = 0.1"), "[uncertainty] Q", "unknown key; the keys are ts, T, K, alpha"),
    (
        config(extra='[[disturbance]]\nkind = "Gaussian"\nsdt = 1'),
        "[[disturbance]] 1 sdt",
        "unknown key; the keys are kind, mean, std, channel",
    ),
    (config(study="[study]\nruns = 2"), "[study] steps", "required"),
    (config(study='[study]\nsteps = "abc"\nruns = 2'), "[study] steps", "steps must be an integer, got str"),
    (config(study='[study]\nsteps = 100\nruns = "ten"'), "[study] runs", "runs must be an integer, got str"),
    (
        config(controller='[controller]\nlam = [-0.5]\ngamma = "x"'),
        "[controller] gamma",
        "gamma must be a number, got 'x'",
    ),
    (
        config(grid='[grid]\nsigma = { linspace = [0, 1, "a"] }'),
        "[grid] sigma",
        "linspace num must be an integer, got str",
    ),
    (config(extra='[uncertainty]\nK = "a"'), "[uncertainty] K", 'uncertainty["K"] must be a real number'),
    (config(plant='plant = "ShipCourse"\nstudy = 3', study=None), "[study]", "must be a table"),
    (config(study="[study]\nsteps = 100\nruns = 0"), "[study] runs", "runs must be an integer >= 1, got 0"),
    (
        config(study="[study]\nsteps = 100\nruns = 2\nthreads = 0"),
        "[study] threads",
        "threads must be an integer in [1, 1024]",
    ),
    (config(grid="[grid]\ngamma = [1.5]"), "[grid] gamma", "gamma must be in the open interval (-1, 1), got 1.5"),
    (
        config(grid="[grid]\nuncertainty.K = [10]"),
        "[grid] uncertainty.K",
        'uncertainty["K"] must be a relative half-width below 1',
    ),
    (
        config(grid="[grid]\nK = [0.1]"),
        "[grid] K",
        "a parameter of ShipCourse, not of the controller: write plant.K (the true plant's value; the model keeps",
    ),
    (config(grid="[grid]\nplant.T = [-1.0]"), "[grid] plant.T", "ShipCourse.T must be a finite number > 0, got -1"),
    (config(grid="[grid]\nmodel.Q = [1.0]"), "[grid] model.Q", "unknown key; the keys are lam, gamma,"),
    (
        config(extra="[uncertainty]\nK = 10"),
        "[uncertainty] K",
        'uncertainty["K"] must be a relative half-width below 1',
    ),
    (config(extra="[plant_params]\nT = -1"), "[plant_params] T", "ShipCourse.T must be a finite number > 0, got -1"),
    (
        config(extra='[[disturbance]]\nkind = "Gaussian"\nstd = -1'),
        "[[disturbance]] 1 std",
        "Gaussian.std must be a finite number >= 0, got -1",
    ),
    (config(study="[study]\nsteps = 100\nruns = 2\nx0 = [1, 2, 3]"), "[study] x0", "x0 has length 3"),
    (config(grid="[grid]\nlam = [[-0.5, 0.1]]"), "[grid] lam", "lam has length 2, but the plant has relative degree"),
    (
        config(plant='plant = "ShipCourse"\nunits = { x = "deg" }'),
        "units",
        "units must be None, a unit string or a dict",
    ),
]


@pytest.mark.parametrize("text, key, problem", BAD_FILES)
def test_every_problem_with_a_file_is_one_line_naming_file_key_and_problem(
    tmp_path, monkeypatch, capsys, text, key, problem
):
    cfg = tmp_path / "bad.toml"
    if text is not None:
        cfg.write_text(text)
    out = tmp_path / "out" / "r"
    with pytest.raises(ConfigError) as info:
        main(["sweep", str(cfg), "--out", str(out)])
    err = info.value
    assert (err.path, err.key) == (str(cfg), key) and problem in err.problem
    assert str(err) == (f"{cfg}: {key}: {err.problem}" if key else f"{cfg}: {err.problem}")
    assert isinstance(err, sr.ParameterError) and isinstance(err, ValueError)
    # The console script: that one line on stderr, status 2, nothing written.
    monkeypatch.setattr(sys, "argv", ["smpc-rs", "sweep", str(cfg), "--out", str(out)])
    capsys.readouterr()
    assert entry_point() == 2
    captured = capsys.readouterr()
    assert captured.err == f"smpc-rs sweep: {err}\n" and captured.out == ""
    assert not out.parent.exists()


def test_the_console_script_prints_one_line_and_exits_with_2(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(config(study="[study]\nsteps = 100\nruns = 0"))
    proc = subprocess.run(
        ["smpc-rs", "sweep", str(cfg), "--out", str(tmp_path / "r")], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"smpc-rs sweep: {cfg}: [study] runs: runs must be an integer >= 1, got 0\n"
