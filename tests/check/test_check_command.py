"""``touchteleop check control --json`` as a user runs it: one short episode, figures on the last line.

No targets are asserted here (the controller tests own those); this checks the command's
contract: it runs headless, the JSON object carries the documented keys, the figures are
finite numbers and the true stiffness is the one asked for.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

KEYS = ("k_true", "k_est", "k_err_pct", "peak_force_n", "settle_s", "rms_force_err_n", "max_force_err_n",
        "contact_losses", "align_err_deg_static", "align_err_deg_sliding", "max_torque_nm",
        "max_torque_rate_nm_s")


@pytest.mark.timeout(120)
def test_check_control_json_on_a_soft_flat_surface() -> None:
    cmd = [sys.executable, "-m", "touchteleop", "check", "control", "--surface", "flat", "--stiffness", "600",
           "--speed", "0.04", "--hold", "1.0", "--stroke", "0.02", "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=110)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert "true stiffness" in proc.stdout  # the human table comes first
    result = json.loads(lines[-1])
    assert result["error"] is None
    for key in KEYS:
        assert key in result, key
    assert result["k_true"] == pytest.approx(600.0)
    for key in KEYS:
        if key == "settle_s" and result[key] is None:
            continue  # null = not inside +-5 % at the end of the hold: a measured figure, not a fault
        assert isinstance(result[key], (int, float)) and math.isfinite(result[key]), (key, result[key])
    assert result["scenario"]["speed_m_s"] == pytest.approx(0.04)


def test_contact_losses_use_the_controllers_hysteresis_on_the_true_force() -> None:
    from touchteleop.check.episode import count_losses

    impulse_then_light = [0.0, 5.0] + [0.2] * 10 + [1.0] * 10  # a 1-step impact does not make contact
    assert count_losses(np.array(impulse_then_light), 0.8, 4, 0.3, 5) == 0
    lifts = [1.0] * 10 + [0.0] * 6 + [0.1] * 3 + [1.0] * 10 + [0.0] * 4 + [1.0] * 5  # one lift, one short gap
    assert count_losses(np.array(lifts), 0.8, 4, 0.3, 5) == 1


def test_sweep_runs_across_the_cylinder_axis_and_baselines_run() -> None:
    from touchteleop.check.episode import Scenario, run_scenario, sweep_direction
    from touchteleop.sim.surfaces import SurfaceGeometry

    sc = Scenario(surface="cylinder", axis_deg=30.0, stroke_m=0.02, speed_m_s=0.05, hold_s=0.6,
                  driver="impedance")
    cfg = sc.config()
    geo = SurfaceGeometry.from_config(cfg.surface)
    assert abs(float(np.dot(sweep_direction(geo), geo.axis[:2]))) < 1e-12
    r = run_scenario(cfg, sc)
    assert r["error"] is None and r["driver"] == "impedance" and r["k_est"] is None
    assert r["rms_force_err_n"] is not None and math.isfinite(r["rms_force_err_n"])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, abs(float(a @ b)))))


@pytest.mark.parametrize("lock", ["true-normal", "true-reference"])
def test_truth_locks_read_the_simulators_normal_while_sliding(lock: str) -> None:
    from touchteleop.check.episode import Scenario, _segment, run_until_regulate, sweep_direction
    from touchteleop.check.truth_lock import install_lock

    sc = Scenario(surface="cylinder", radius_m=0.1, stiffness_n_per_m=3000.0, speed_m_s=0.05, lock=lock)
    cfg = sc.config()
    ep = run_until_regulate(cfg, 15.0)
    install_lock(ep.controller, ep.robot, lock)
    geo = ep.robot.scene.surface
    start = ep.ref_xy.copy()
    end = start + 0.03 * sweep_direction(geo)
    gaps, turned = [], []
    al = ep.controller.alignment
    for p in _segment(start, end, sc.speed_m_s, 0.5, cfg.sim.timestep_s):
        ep.ref_xy = p
        ep.step()
        if al.sliding:
            truth = ep.robot.true_inward_normal()
            seen = al.axis if lock == "true-reference" else al.normal_w
            gaps.append(_angle_deg(seen, truth))
            turned.append(_angle_deg(al.axis, np.array([0.0, 0.0, -1.0])))
    assert len(gaps) > 200
    assert max(turned) > 5.0  # 30 mm over a 0.1 m cylinder: the normal turns some 15 deg
    # one period of motion separates the reading from the truth it is compared with
    assert max(gaps) < 0.1, max(gaps)
    if lock == "true-reference":  # the curve governor reads the true curvature, not what the wrench's lock learnt
        centre_path_per_m = 1.0 / (0.1 + cfg.tool.contact_radius_m)
        assert ep.controller.governor.curvature_per_m == pytest.approx(centre_path_per_m, rel=0.1)


def test_a_truth_lock_needs_a_controller_with_a_surface_lock() -> None:
    from touchteleop.check.episode import Scenario

    with pytest.raises(ValueError, match="no surface lock"):
        Scenario(driver="impedance", lock="true-normal").overrides()
    with pytest.raises(ValueError, match="lock must be one of"):
        Scenario(lock="psychic").overrides()
