"""Scenario S2 and ``smpc-rs constrained`` (issue 14): the table's numbers are the runs'
own, recomputed here from the trajectories; the horizon law meets the issue's quality
targets; the limits hold in every row; do-mpc's result file joins the table."""

import csv
import json
import math

import numpy as np
from hostile import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import smpc_rs as sr
from smpc_rs.apps.cli import main
from smpc_rs.apps.constrained import HORIZON_LAW, S2, SETTLE_BAND, Scenario, run_s2, s2_metrics, uncertain_s2


def test_metrics_are_what_they_say():
    t = np.arange(S2.steps) * S2.ts
    y = S2.course * (1 - np.exp(-t / 20.0)) + 0.03 * np.exp(-t / 20.0) * np.sin(t / 5.0)
    u = np.clip(np.sin(t / 50.0), -0.5, 0.5)
    m = s2_metrics(y, u, 2e-5)
    e = np.abs(y - S2.course)
    last_out = max(k for k in range(S2.steps) if e[k] >= 0.01)
    assert m["settle_s"] == (last_out + 1) * S2.ts
    assert m["overshoot_pct"] == max(0.0, (y.max() - 0.2) / 0.2 * 100)
    assert math.isclose(m["iae"], float(np.sum(e)) * S2.ts)
    assert math.isclose(m["max_rudder_deg"], math.degrees(0.5))
    assert math.isclose(m["max_rate_deg_s"], math.degrees(np.max(np.abs(np.diff(np.r_[0.0, u])))))
    assert m["us_per_step"] == 20.0
    tail = y[-S2.steps // 10 :]
    assert math.isclose(m["steady_error_deg"], math.degrees(float(np.mean(tail - 0.2))), rel_tol=1e-12, abs_tol=1e-12)


@settings(max_examples=examples(200))
@given(st.floats(-0.0099, 0.0099), st.integers(10, 2000), st.floats(1.0, 500.0))
def test_an_offset_inside_the_band_is_reported_beside_the_settle_time(offset, steps, tau):
    """A run that enters the band and stays off the course by ``offset`` counts as settled;
    its steady error says by how much."""
    sc = Scenario(steps=steps)
    t = np.arange(steps) * sc.ts
    y = (sc.course + offset) * (1 - np.exp(-t / tau))
    m = s2_metrics(y, np.zeros(steps), 0.0, sc)
    tail = y[-max(1, steps // 10) :]
    assert m["steady_error_deg"] == math.degrees(float(np.mean(tail - sc.course)))
    if abs(y[-1] - sc.course) < SETTLE_BAND and np.exp(-t[-max(1, steps // 10)] / tau) < 1e-12:
        assert math.isclose(m["steady_error_deg"], math.degrees(offset), rel_tol=1e-6, abs_tol=1e-12)


def test_horizon_law_meets_the_quality_targets():
    res, m = run_s2(sr.SMPC(**HORIZON_LAW, **S2.limits()), repeat=1)
    assert m["settle_s"] <= 80 and m["overshoot_pct"] <= 10 and m["iae"] <= 8
    assert m["max_rudder_deg"] <= 35 + 1e-12 and m["max_rate_deg_s"] <= 2.32 * (1 + 1e-12)
    one, m1 = run_s2(sr.SMPC(lam=[-0.95], gamma=-0.9, sigma=0.0, **S2.limits()), repeat=1)
    assert m1["iae"] > 1.5 * m["iae"], "the one-step law is clearly worse"


def test_uncertain_study_counts_lost_runs():
    r = uncertain_s2(runs=40)
    assert r["runs"] == 40 and r["lost"] == 0 and r["worst_settle_s"] < 150


def test_constrained_command_writes_the_table_and_plots(tmp_path, capsys):
    dompc = tmp_path / "dompc.json"
    y = list(np.full(S2.steps, 0.2))
    dompc.write_text(
        json.dumps({"y": y, "u": [0.0] * S2.steps, "metrics": s2_metrics(np.array(y), np.zeros(S2.steps), 0.02)})
    )
    out = tmp_path / "s2"
    assert main(["constrained", "--out", str(out), "--dompc", str(dompc), "--uncertain-runs", "20"]) == 0
    printed = capsys.readouterr().out
    for name in ("constrained.csv", "constrained.md", "constrained_course.png", "constrained_rudder.png"):
        assert (out / name).stat().st_size > 0 and f"wrote {out / name}" in printed
    rows = list(csv.DictReader(open(out / "constrained.csv")))
    assert [r["law"].split(" ")[0] for r in rows] == ["one-step", "horizon", "do-mpc"]
    # The horizon row is the run of HORIZON_LAW (time per step aside).
    _, m = run_s2(sr.SMPC(**HORIZON_LAW, **S2.limits()), repeat=1)
    for key in ("settle_s", "steady_error_deg", "overshoot_pct", "iae", "max_rudder_deg", "max_rate_deg_s"):
        assert math.isclose(float(rows[1][key]), m[key], rel_tol=1e-12), key
    # The one-step row settles inside the band with an offset, said beside its settle time.
    assert float(rows[0]["settle_s"]) < 100 and float(rows[0]["steady_error_deg"]) < -0.2
    assert float(rows[2]["steady_error_deg"]) == 0.0, "do-mpc's (written without it): from its y"
    for row in rows[:2]:
        assert float(row["max_rate_deg_s"]) <= 2.32 * (1 + 1e-12) and float(row["max_rudder_deg"]) <= 35 + 1e-12
    md = (out / "constrained.md").read_text()
    assert "20 runs, nominal model): 0 runs lost" in md and "Course keeping" in md
