"""sweep: grid points, common random numbers, tables, and the TOML command line."""

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs import disturbance as dist
from smpc_rs.apps.cli import main

SHIP = sr.models.ShipCourse()
BASE = sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5)
ARGS = dict(
    runs=24,
    steps=300,
    x0=[-0.05, 0.0],
    disturbance=dist.Gaussian(0.05, 0.01),
    uncertainty={"K": 0.2},
    seed=3,
    record=[0],
)


def test_each_point_is_the_monte_carlo_of_its_controller_with_common_draws():
    sw = sr.sweep(SHIP, BASE, grid={"gamma": [-0.5, 0.3], "sigma": [0.0, 0.6]}, **ARGS)
    assert sw.points == [
        {"gamma": -0.5, "sigma": 0.0},
        {"gamma": -0.5, "sigma": 0.6},
        {"gamma": 0.3, "sigma": 0.0},
        {"gamma": 0.3, "sigma": 0.6},
    ]
    for point, res in zip(sw.points, sw.results):
        direct = sr.monte_carlo(SHIP, sr.SMPC(lam=[-0.5], **point), **ARGS)
        for m in ("rms_error", "tv_u", "diverged_at"):
            np.testing.assert_array_equal(res.metrics[m], direct.metrics[m])
        # common random numbers: the same plant and disturbance draws at every point
        np.testing.assert_array_equal(res.params["K"], sw.results[0].params["K"])
        np.testing.assert_array_equal(res.trajectories[0].d, sw.results[0].trajectories[0].d)
    assert not np.array_equal(sw.results[0].metrics["rms_error"], sw.results[3].metrics["rms_error"])


def test_uncertainty_levels_lam_and_bounds_as_grid_keys():
    sw = sr.sweep(
        SHIP, BASE, grid={"uncertainty.K": [0.0, 0.3], "lam": [[-0.5], [-0.8]], "u_max": [None, 100.0]}, **ARGS
    )
    assert len(sw.points) == 8
    for point, res in zip(sw.points, sw.results):
        if point["uncertainty.K"] == 0.0:
            assert np.all(res.params["K"] == 0.063)
        else:
            assert res.params["K"].std() > 0.005
        assert point["lam"] in ((-0.5,), (-0.8,))
        if point["u_max"] is not None:
            assert np.nanmax(res.trajectories[0].u) <= 100.0


def test_tables():
    sw = sr.sweep(SHIP, BASE, grid={"gamma": [-0.5, 0.3]}, **ARGS)
    df = sw.to_pandas()
    assert len(df) == 2 * 24
    assert list(df.columns[:3]) == ["point", "gamma", "run"]
    np.testing.assert_array_equal(df[df.point == 1]["rms_error"].to_numpy(), sw.results[1].metrics["rms_error"])
    agg = sw.aggregate()
    assert len(agg) == 2 and "diverged_fraction" in agg
    assert agg.loc[1, "mean_tv_u"] == pytest.approx(np.mean(sw.results[1].metrics["tv_u"]))


@pytest.mark.parametrize(
    "grid",
    [
        {"gamma": [-0.5, 0.3], "plant.T": [100.0, 120.0]},
        {"uncertainty.K": [0.0, 0.3], "lam": [[-0.5], [-0.8]], "u_max": [None, 100.0]},
        {"horizon": [1, 2], "weight": [0, 0.5]},  # an int and a float key
        {"uncertainty.K": [0.1, sr.uncertainty.Normal(0.05)]},  # objects
        {"gamma": [np.array(0.2), 0.1, np.array(0.2)]},  # kept as given: unhashable
    ],
    ids=["floats", "tuples-and-None", "ints", "objects", "arrays"],
)
def test_the_sweeps_table_is_each_points_table_with_its_grid_values(grid):
    # The obvious construction: each point's own to_pandas() with the point's grid values
    # and number inserted in front, the frames concatenated.
    import pandas as pd

    sw = sr.sweep(SHIP, BASE, grid=grid, runs=3, steps=60, seed=5)
    frames = []
    for p, (point, res) in enumerate(zip(sw.points, sw.results)):
        df = res.to_pandas()
        for key, value in reversed(list(point.items())):
            df.insert(0, key, [value] * len(df) if isinstance(value, tuple) else value)
        df.insert(0, "point", p)
        frames.append(df)
    pd.testing.assert_frame_equal(sw.to_pandas(), pd.concat(frames, ignore_index=True))
    # The picture's grid keys: each point's distinct values, in order, unhashable ones too.
    from smpc_rs.plotting import _distinct

    for key in grid:
        values = [point[key] for point in sw.points]
        assert _distinct(values) == [v for i, v in enumerate(values) if v not in values[:i]]


def test_bad_grids():
    with pytest.raises(ValueError, match="grid key 'Q' is not a parameter of the controller"):
        sr.sweep(SHIP, BASE, grid={"Q": [1]}, **ARGS)
    with pytest.raises(ValueError, match="every grid entry needs at least one value"):
        sr.sweep(SHIP, BASE, grid={"gamma": []}, **ARGS)
    with pytest.raises(ValueError, match=r"gamma must be in the open interval \(-1, 1\), got 1.5"):
        sr.sweep(SHIP, BASE, grid={"gamma": [1.5]}, **ARGS)


CONFIG = """
plant = "ShipCourse"
[controller]
lam = [-0.5]
[study]
steps = 300
runs = 10
seed = 3
x0 = [-0.05, 0.0]
reference = { sine = { amplitude = 0.1, period = 600 } }
[[disturbance]]
kind = "Gaussian"
mean = 0.05
std = 0.01
[[disturbance]]
kind = "Sine"
amplitude = 0.01
period = 100
channel = ["x", 1]
[uncertainty]
K = 0.2
T = { normal = 0.05 }
[grid]
gamma = { linspace = [-0.5, 0.5, 3] }
sigma = [0.0, 0.5]
"""


@pytest.mark.parametrize("pyarrow", ["installed", "missing"])
def test_sweep_command_writes_the_per_run_table(tmp_path, capsys, monkeypatch, pyarrow):
    import pandas as pd

    if pyarrow == "missing":
        monkeypatch.setitem(__import__("sys").modules, "pyarrow", None)
    cfg = tmp_path / "s.toml"
    cfg.write_text(CONFIG)
    assert main(["sweep", str(cfg), "--out", str(tmp_path / "out" / "res")]) == 0
    files = {p.name for p in (tmp_path / "out").iterdir()}
    table_name = "res.parquet" if pyarrow == "installed" else "res.csv"
    assert files == {table_name, "res_aggregate.csv", "res_aggregate.png"}
    table = (
        pd.read_parquet(tmp_path / "out" / table_name)
        if table_name.endswith("parquet")
        else pd.read_csv(tmp_path / "out" / table_name)
    )
    assert len(table) == 6 * 10
    k = np.arange(302)
    direct = sr.monte_carlo(
        SHIP,
        sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5),
        300,
        10,
        reference=0.1 * np.sin(2 * np.pi * k / 600),
        x0=[-0.05, 0.0],
        disturbance=dist.Gaussian(0.05, 0.01) + dist.Sine(0.01, 100, channel=("x", 1)),
        uncertainty={"K": 0.2, "T": sr.uncertainty.Normal(0.05)},
        seed=3,
    )
    row = table[(table.gamma == 0.0) & (table.sigma == 0.5)]
    np.testing.assert_allclose(row["rms_error"].to_numpy(), direct.metrics["rms_error"], rtol=1e-15)
    line = capsys.readouterr().out
    diverged = table["diverged"].astype(bool).mean()
    assert line.startswith("6 grid points x 10 runs = 60 runs in ") and line.count("\n") == 1
    assert f": {diverged:.1%} diverged; lowest mean rms_error " in line
    agg = pd.read_csv(tmp_path / "out" / "res_aggregate.csv")
    best = agg.loc[agg["mean_rms_error"].idxmin()]
    assert f"{best.mean_rms_error:.3g} at gamma = {best.gamma:g}, sigma = {best.sigma:g}; wrote" in line
    # grid values as entered: linspace [-0.5, 0.5, 3] holds exactly -0.5, 0, 0.5
    assert sorted(set(agg["gamma"])) == [-0.5, 0.0, 0.5]


def test_sweep_file_units_are_checked(tmp_path):
    from smpc_rs.apps.config import load_units

    cfg = tmp_path / "u.toml"
    cfg.write_text('plant = "ShipCourse"\nunits = "deg"\n' + CONFIG.split("\n", 2)[2])
    assert load_units(cfg) == "deg"
    cfg.write_text('plant = "ShipCourse"\nunits = { x = "deg" }\n')
    with pytest.raises(sr.ParameterError, match='units must be None, a unit string or a dict with keys "y" and/or "u"'):
        load_units(cfg)


def test_sweep_config_errors(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('plant = "Boat"\n[grid]\ngamma = [0.1]\n[study]\nsteps = 10\nruns = 1\n')
    with pytest.raises(ValueError, match="plant must name a class of smpc_rs.models, got 'Boat'"):
        main(["sweep", str(cfg), "--out", str(tmp_path / "x")])
    cfg.write_text(
        'plant = "ShipCourse"\n[controller]\nlam = [-0.5]\n[study]\nsteps = 10\nruns = 1\n[[disturbance]]\nkind = "Wind"\n[grid]\ngamma = [0.1]\n'
    )
    with pytest.raises(ValueError, match="disturbance kind must name a class of smpc_rs.disturbance, got 'Wind'"):
        main(["sweep", str(cfg), "--out", str(tmp_path / "x")])
