"""Scenario S3 (``smpc_rs.course_keeping``): its loop against ``simulate``, the PID against
its formula, the PID grid against the Nomoto loop's poles, and the report's files."""

from __future__ import annotations

import numpy as np
import pytest

import smpc_rs as sr
from smpc_rs.apps import course_keeping as ck
from smpc_rs.apps import machine

SHORT = ck.Scenario(minutes=1.0, transient_minutes=0.25)


def test_the_loop_is_simulate_on_the_same_wind():
    wind, _ = SHORT.signals()
    res = ck.run_row(ck.ROWS[0], SHORT)  # the true state: no sensor noise reaches the law
    ctrl = sr.SMPC(
        lam=ck.STATE_DESIGN["lam"],
        gamma=-0.95,
        sigma=0.0,
        integral_gain=0.05,
        u_min=-SHORT.u_max,
        u_max=SHORT.u_max,
        du_max=SHORT.du_max,
    )
    ref = sr.simulate(SHORT.ship(), ctrl, SHORT.steps, disturbance=wind, model=SHORT.model())
    # The loop adds f + g u + d_gain d; the engine fuses the two products: rounding apart.
    np.testing.assert_allclose(res.y, ref.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-9)


def test_the_wind_and_noise_are_the_scenarios():
    wind, noise = ck.Scenario(minutes=100.0, seed=3).signals()
    k = np.arange(wind.size)
    rest = wind - 0.05 - 0.02 * np.sin(2 * np.pi * k * 0.1 / 300.0)
    assert rest.std() == pytest.approx(0.01, rel=0.02) and abs(rest.mean()) < 3e-4
    assert noise.std() == pytest.approx(np.radians(0.05), rel=0.02)


def test_the_pid_is_its_formula_with_conditional_integration():
    sc = ck.Scenario(rate_deg_s=1e6)  # no rate limit: the box alone
    pid, twin = ck.PID(2.0, 50.0, 0.01, sc), sc.ekf()
    integral, u_prev = 0.0, None
    saturated = 0
    for y in [0.1, 0.12, 0.2, 0.3, 0.3, 0.2, -0.4, -0.5, -0.5]:
        u = pid.step(y)
        twin.step(y, u_prev)
        psi, nxt = twin.state
        e, rate = psi, (nxt - psi) / sc.ts
        wanted = -(2.0 * e + 50.0 * rate + 0.01 * integral)
        held = float(np.clip(wanted, -sc.u_max, sc.u_max))
        assert u == pytest.approx(held, rel=1e-12)
        pushes_past = (wanted > sc.u_max and e < 0) or (wanted < -sc.u_max and e > 0)
        if not pushes_past:
            integral += e * sc.ts
        u_prev = u
        saturated += abs(wanted) > sc.u_max
    assert saturated >= 2
    assert pid.integral == pytest.approx(integral, rel=1e-12)


def test_the_pid_grid_places_the_nomoto_loops_poles():
    sc = ck.Scenario()
    K, T = sc.model().params["K"], sc.model().params["T"]
    triples = list(ck.pid_grid(sc))
    n_ti = len(ck.PID_INTEGRAL_TIMES)
    assert len(triples) == len(ck.PID_FREQUENCIES) * len(ck.PID_DAMPINGS) * n_ti
    loops = [(w, z) for w in ck.PID_FREQUENCIES for z in ck.PID_DAMPINGS]
    for i, (w, zeta) in enumerate(loops):
        for j, ti in enumerate(ck.PID_INTEGRAL_TIMES):
            kp, kd, ki = triples[i * n_ti + j]
            # T psi'' + psi' = K delta with delta = -kp psi - kd psi': s^2 + (1 + K kd)/T s + K kp/T.
            roots = np.roots([1.0, (1 + K * kd) / T, K * kp / T])
            assert np.prod(roots).real == pytest.approx(w**2, rel=1e-9)  # w_n^2
            assert -np.sum(roots).real == pytest.approx(2 * zeta * w, rel=1e-9)  # 2 zeta w_n
            assert ki == (0.0 if ti is None else pytest.approx(kp / ti, rel=1e-12))


def test_the_report_writes_its_table_figure_and_data(tmp_path):
    files = ck.write_report(tmp_path, runs=2, scenario=ck.Scenario(minutes=0.5, transient_minutes=0.1))
    md = (tmp_path / "course_keeping.md").read_text()
    assert [p.name for p in files] == ["course_keeping.md", "course_keeping.json", "course_keeping.png"]
    assert md.count("\n| SMPC") >= 4 and "| PID + EKF" in md and "kp = " in md
    assert f"Times per step measured on {machine.describe()}." in md
    assert (tmp_path / "course_keeping.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_command_writes_the_report(tmp_path, capsys):
    from smpc_rs.apps.cli import main

    assert main(["course-keeping", "--out", str(tmp_path), "--runs", "1", "--minutes", "0.4"]) == 0
    printed = capsys.readouterr().out
    assert "| PID + EKF (grid-searched gains) |" in printed and f"wrote {tmp_path / 'course_keeping.png'}" in printed


def test_the_horizon_search_picks_by_the_pid_rule():
    sc = ck.Scenario(minutes=0.5, transient_minutes=0.1)
    design, points = ck.horizon_design_search(sc)
    assert len(points) == len(ck.HORIZON_TIME_CONSTANTS) * len(ck.HORIZON_RATE_WEIGHTS)
    allowed = [p for p in points if p["at_rate_limit"] <= 0.05] or points
    best = min(allowed, key=lambda p: p["rms_error"])
    assert design == ck.horizon_design(best["tau"], best["rate_weight"], sc.ts)
    assert design["lam"] == [pytest.approx(-np.exp(-sc.ts / best["tau"]), rel=1e-15)]
    assert design["horizon"] == 20 and design["integral_gain"] == 0.05


def _sci(x: float) -> str:
    """``4.61e-4``: the README's way of writing the report's ``4.61e-04``."""
    mantissa, exponent = f"{x:.2e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def test_the_readme_and_the_guide_quote_the_recorded_s3_run():
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    data = json.loads((root / "docs" / "s3" / "course_keeping.json").read_text())
    law, pid = data["table"][ck.HORIZON_ROW], data["table"][ck.PID_ROW]
    limit_cycles = int(np.sum(np.array(data["robustness"][ck.HORIZON_ROW]["rms_error"]) > 1e-2))
    readme = (root / "README.md").read_text()
    guide = (root / "docs" / "guides" / "real_sensors.md").read_text()
    for text in (readme, guide):
        assert _sci(law["rms_error"]) in text and _sci(pid["rms_error"]) in text
        assert f"{law['rms_rate_deg_s']:.3f}" in text and f"{pid['rms_rate_deg_s']:.3f}" in text
    assert f"{round(100 * limit_cycles / len(data['robustness'][ck.PID_ROW]['rms_error']))} % of 1,000 ships" in readme
    assert f"{limit_cycles} of the 1,000 ships" in guide


def test_the_robust_designs_table_is_the_recorded_runs_and_says_what_the_guide_says():
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    data = json.loads((root / "docs" / "s3" / "course_keeping.json").read_text())
    table = (root / "docs" / "s3" / "robust_designs.md").read_text()
    rows = {
        cells[0]: cells[1:]
        for cells in ([c.strip() for c in line.split("|")[1:-1]] for line in table.splitlines())
        if cells and (cells[0].startswith("SMPC") or cells[0].startswith("PID"))
    }
    assert len(rows) == 9
    # the searched design (7 s, 1e-8) on the nominal ship is the report's horizon row
    law = data["table"][ck.HORIZON_ROW]
    assert rows["SMPC horizon law, 7 s, 1e-08"][:2] == [f"{law['rms_error']:.2e}", f"{law['rms_rate_deg_s']:.3f}"]
    cycling = {name: int(cells[4].split()[0]) for name, cells in rows.items()}
    assert all(cycling[f"SMPC horizon law, {tau} s, {rw}"] > 0 for tau in (7, 10) for rw in ("1e-08", "1e-07"))
    assert all(cycling[f"SMPC horizon law, {tau} s, {rw}"] == 0 for tau in (14, 20) for rw in ("1e-08", "1e-07"))
    assert cycling[ck.PID_ROW] == 0
    guide = (root / "docs" / "guides" / "real_sensors.md").read_text()
    assert "surfaces of 14 s and 20 s cycle on none" in guide and '--8<-- "docs/s3/robust_designs.md"' in guide
