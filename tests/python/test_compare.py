"""The SMPC-vs-SMC comparison: its numbers are the metrics of its runs, and the
statements of docs/guides/theory_checks.md about chattering hold."""

import numpy as np
from oracle import numpy_metrics

from smpc_rs.apps.cli import main
from smpc_rs.apps.compare import STEPS, TRANSIENT_STEPS, compare_setup, run_compare


class Window:
    """A SimulationResult-like view of steps [a, b)."""

    def __init__(self, res, a, b):
        for key in ("y", "y_ref", "s", "u", "eta", "d", "y_hat", "d_hat"):
            setattr(self, key, getattr(res, key)[a:b])
        self.steps, self.ts = b - a, res.ts


def test_rows_are_the_window_metrics_of_the_runs():
    rows, runs = run_compare(compare_setup())
    assert len(rows) == 2 * 4 * 2
    for row in rows:
        res = runs[(row["disturbance"], row["controller"])]
        a, b = (0, TRANSIENT_STEPS) if row["regime"].startswith("transient") else (STEPS // 2, STEPS)
        want = numpy_metrics(Window(res, a, b), 0, 0.25)
        for name in ("rms_error", "max_abs_u", "tv_u", "du_sign_changes", "rms_du", "hf_share"):
            assert np.isclose(row[name], want[name], rtol=1e-9, atol=1e-15), (row["controller"], name)


def test_chattering_claim_holds_in_steady_state_but_not_in_the_transient():
    rows, _ = run_compare(compare_setup())
    get = {(r["disturbance"], r["regime"].split()[0], r["controller"]): r for r in rows}
    for dist in compare_setup().disturbances:
        smpc_t = get[(dist, "transient", "SMPC gamma=0.5 sigma=0.5")]
        sign_t = get[(dist, "transient", "ReachingLawSMC")]
        layer_t = get[(dist, "transient", "BoundaryLayerSMC")]
        # transient: the paper's SMPC (gamma > 0) alternates every step and has ~10x the variation
        assert smpc_t["du_sign_changes"] > 0.75 * TRANSIENT_STEPS
        assert smpc_t["tv_u"] > 5 * max(sign_t["tv_u"], layer_t["tv_u"])
        # steady state: SMPC is smooth, the pure sign law chatters, the boundary layer is as smooth as SMPC
        smpc_s = get[(dist, "steady", "SMPC gamma=0.5 sigma=0.5")]
        sign_s = get[(dist, "steady", "ReachingLawSMC")]
        layer_s = get[(dist, "steady", "BoundaryLayerSMC")]
        assert sign_s["du_sign_changes"] > 0.8 * (STEPS // 2) and sign_s["hf_share"] > 0.5
        assert smpc_s["du_sign_changes"] < 20 and smpc_s["hf_share"] < 1e-4
        assert sign_s["tv_u"] > 500 * smpc_s["tv_u"]
        assert abs(layer_s["tv_u"] - smpc_s["tv_u"]) < 0.01 * smpc_s["tv_u"] + 1e-12


def test_compare_command_writes_table_and_plots(tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"compare.csv", "compare.md", "compare_1.png", "compare_2.png"}
    md = (tmp_path / "compare.md").read_text()
    assert md.count("\n") == 2 + 16 and "| constant d=0.05 | transient (0-10 s) | SMPC gamma=0.5 sigma=0.5 |" in md
    assert md in capsys.readouterr().out


def test_stability_map_command(tmp_path, capsys):
    out = tmp_path / "map.png"
    assert main(["stability-map", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "agree at 780 of 780 grid points" in capsys.readouterr().out
