"""`smpc-rs reproduce`: figures and CSV from the paper's Example 1."""

import subprocess
import sys

import numpy as np

import smpc_rs as sr
from smpc_rs.apps.cli import CSV_COLUMNS, main
from smpc_rs.apps.example import DISTURBANCE, RUDDER_LIMIT, X0, example1_runs, reference_course, settings


def test_reproduce_writes_three_figures_and_the_numbers(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path), "--steps-exact", "400", "--steps-bounded", "600"]) == 0
    for name in ("fig1_course.png", "fig2_rudder.png", "fig3_sliding.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, name
    out = capsys.readouterr().out
    assert "paper_exact: max|delta| =" in out and "rudder_bounded:" in out

    # The CSV is the run, recomputed independently here from the stated choices.
    exact = np.genfromtxt(tmp_path / "paper_exact.csv", delimiter=",", names=True)
    assert exact.dtype.names == CSV_COLUMNS and exact.shape == (400,)
    res = sr.simulate(
        sr.models.ShipCourse(ts=0.1),
        sr.SMPC(lam=[-0.5], gamma=0.5, sigma=0.5),
        400,
        reference_course(400),
        X0,
        None,
        DISTURBANCE,
    )
    np.testing.assert_array_equal(exact["psi_rad"], res.y)
    np.testing.assert_array_equal(exact["delta_rad"], res.u)
    np.testing.assert_array_equal(exact["s_rad"], res.s)
    np.testing.assert_array_equal(exact["t_s"], np.arange(400) * 0.1)

    bounded = np.genfromtxt(tmp_path / "rudder_bounded.csv", delimiter=",", names=True)
    assert bounded.shape == (600,)
    assert np.max(np.abs(bounded["delta_rad"])) == RUDDER_LIMIT
    assert np.max(np.abs(exact["delta_rad"])) > 1000, "the exact law asks for a rudder far beyond any stop"


def test_example_runs_state_their_choices():
    exact, bounded = example1_runs(10, 10)
    items = settings()
    for item in ("ts = 0.1 s", "Λ = [-0.5]", "γ = 0.5", "σ = 0.5", "λ = 0 (law (14))"):
        assert item in items
    assert "an initial yaw rate of 0.5 rad/s" in " ".join(items), "x2(0) = 0 said plainly"
    assert "unbounded rudder" in exact.title and "±35°" in bounded.title
    assert bounded.controller.u_min == -RUDDER_LIMIT


def test_reproduce_without_matplotlib_says_how_to_get_it(tmp_path):
    code = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "from smpc_rs.apps.cli import main\n"
        f"sys.exit(main(['reproduce', '--out', {str(tmp_path / 'o')!r}]))\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "pip install 'smpc_rs[plot]'" in proc.stderr
    assert not (tmp_path / "o").exists(), "nothing is written when the figures cannot be"


def test_console_script_is_installed():
    proc = subprocess.run(["smpc-rs", "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("smpc-rs ")


def test_console_script_is_quiet_when_its_pipe_closes(tmp_path):
    proc = subprocess.run(
        f"smpc-rs reproduce --out {tmp_path} --steps-exact 100 --steps-bounded 100 | head -1",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.stdout.startswith("paper_exact:") and "Traceback" not in proc.stderr
