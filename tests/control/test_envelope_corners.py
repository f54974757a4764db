"""The corners of the force-control envelope, scored against the simulator's ground truth.

Short scored episodes (``touchteleop.check.episode``: approach, estimation ramp, a short hold,
a lead-in and a stroke across the centre) at the envelope's hardest corners, with the issue's
targets as the bounds (``targets``): the stiffest surface with the slowest sensor, the softest at
the highest speed, the steepest incline, the tightest curve (also soft, with the slowest sensor).
"""

from __future__ import annotations

import math

import pytest

from touchteleop.check.episode import Scenario, passed, run_scenario, targets
from touchteleop.config import Config


def _run(**kw) -> dict:
    sc = Scenario(**kw)
    r = run_scenario(sc.config(), sc)
    assert r["error"] is None, r["error"]
    return r


def _failures(r: dict) -> dict:
    return {k: (r[k], lim) for k, (lim, ok) in targets(r).items() if ok is False}


@pytest.mark.timeout(300)
def test_stiffest_surface_with_the_slowest_sensor() -> None:
    """50 kN/m with a 5 ms F/T delay (the prior's bound case): no loss, a calm first touch, every target."""
    r = _run(surface="flat", stiffness_n_per_m=50000.0, delay_ms=5.0, speed_m_s=0.05, hold_s=0.5, stroke_m=0.04)
    assert r["contact_losses"] == 0 and r["separated_ms"] <= 2.0
    assert r["peak_force_n"] <= 1.2 * r["target_n"]
    assert passed(r), _failures(r)


@pytest.fixture(scope="module")
def softest_fastest() -> dict:
    return _run(surface="flat", stiffness_n_per_m=300.0, delay_ms=5.0, speed_m_s=0.1, hold_s=0.5, stroke_m=0.08)


@pytest.mark.timeout(300)
def test_softest_surface_at_the_highest_speed_keeps_contact(softest_fastest: dict) -> None:
    r = softest_fastest
    assert r["contact_losses"] == 0
    assert r["peak_force_n"] <= 1.2 * r["target_n"]
    assert r["rms_force_err_n"] <= 0.3, _failures(r)


@pytest.mark.timeout(300)
def test_softest_surface_settles_within_the_hold(softest_fastest: dict) -> None:
    """The ramp ends with the force lagging it by newtons; regulation starts from that force, its blend to F* fed
    forward, and the force is within 5 % of F* inside the 0.5 s hold (it overshot to 8.1 N and was still
    falling at the hold's end when regulation blended from the ramp's target with nothing fed forward)."""
    r = softest_fastest
    assert r["settle_s"] is not None and r["settle_s"] <= 0.45
    assert r["max_force_err_n"] <= 0.2


@pytest.mark.timeout(300)
def test_softest_surface_at_the_highest_speed_meets_every_target(softest_fastest: dict) -> None:
    assert passed(softest_fastest), _failures(softest_fastest)


@pytest.fixture(scope="module")
def steepest_incline() -> dict:
    return _run(surface="incline", angle_deg=30.0, stiffness_n_per_m=10000.0, delay_ms=5.0, speed_m_s=0.05,
                hold_s=0.5, stroke_m=0.06)


@pytest.mark.timeout(300)
def test_steepest_incline_keeps_contact(steepest_incline: dict) -> None:
    r = steepest_incline
    assert r["contact_losses"] == 0
    assert r["peak_force_n"] <= 1.2 * r["target_n"]


@pytest.mark.timeout(300)
def test_steepest_incline_aligns_with_the_normal(steepest_incline: dict) -> None:
    """The first alignment turns 30 deg at its rate limit before the estimation ramp holds the tool still."""
    r = steepest_incline
    assert r["align_err_deg_static"] <= 3.0 and r["align_err_deg_sliding"] <= 3.0, _failures(r)
    assert r["k_err_pct"] is not None and abs(r["k_err_pct"]) <= 10.0


@pytest.mark.timeout(300)
def test_steepest_incline_meets_every_target(steepest_incline: dict) -> None:
    assert passed(steepest_incline), _failures(steepest_incline)


@pytest.fixture(scope="module")
def tightest_curve() -> dict:
    """A 0.1 m cylinder swept across its axis at 0.05 m/s, the full stroke (the normal turns 30 deg each way)."""
    return _run(surface="cylinder", radius_m=0.1, stiffness_n_per_m=3000.0, delay_ms=5.0, speed_m_s=0.05,
                hold_s=0.5)


@pytest.mark.timeout(300)
def test_tightest_curve_keeps_contact(tightest_curve: dict) -> None:
    r = tightest_curve
    assert r["contact_losses"] == 0
    assert r["peak_force_n"] <= 1.2 * r["target_n"]


def test_tightest_curve_keeps_the_contact_every_step(tightest_curve: dict) -> None:
    """The simulated contact holds while the tool slides and turns over the curve: no step without it
    and no double force the step after (the tip had sat nanometres in and a step lifted it clear)."""
    r = tightest_curve
    assert r["min_force_sliding_n"] > 0.5 * r["target_n"] and r["max_force_err_n"] < 1.0, _failures(r)


@pytest.mark.timeout(300)
def test_tightest_curve_meets_the_accuracy_targets(tightest_curve: dict) -> None:
    r = tightest_curve
    assert r["align_err_deg_sliding"] <= 5.0 and r["rms_force_err_n"] <= 0.1, _failures(r)


@pytest.mark.timeout(300)
def test_tightest_curve_on_the_softest_surface_with_the_slowest_sensor_does_not_ring() -> None:
    """500 N/m with 5 ms: at the stroke's ends the simulated cylinder is 25 % stiffer along the normal than at the
    crest where it was estimated, and with the undamped gain margin at 1.2 the force rang there after every
    turn-round (0.38 N RMS, +-1.9 N); the margin covers it."""
    r = _run(surface="cylinder", radius_m=0.1, stiffness_n_per_m=500.0, delay_ms=5.0, speed_m_s=0.05, hold_s=0.5)
    assert r["contact_losses"] == 0
    assert passed(r), _failures(r)


@pytest.mark.timeout(300)
def test_tightest_curve_at_the_highest_speed_keeps_contact_by_slowing() -> None:
    """A 0.1 m cylinder asked for at 0.1 m/s on the stiffest surface with the slowest sensor: its normal would
    turn at 57 deg/s, faster than the surface lock follows (the contact was lost, twice). The curve governor
    slows the reference to the lock's turn rate, and its turn-rounds to the lock's turn acceleration: the
    contact holds at every step, at a governed speed, within the 0.3 N target (0.46 N with turn-rounds at the
    configured acceleration)."""
    r = _run(surface="cylinder", radius_m=0.1, stiffness_n_per_m=50000.0, delay_ms=5.0, speed_m_s=0.1, hold_s=0.5)
    assert r["contact_losses"] == 0 and r["separated_ms"] == 0.0
    assert r["min_force_sliding_n"] > 0.5 * r["target_n"] and r["rms_force_err_n"] <= 0.3, _failures(r)
    turn_max = math.radians(Config().controller.curve_turn_max_deg_s)
    assert r["speed_sliding_m_s"] <= 1.2 * turn_max * 0.1  # at the governor's speed (R 0.1 m), not the 0.1 asked


@pytest.mark.timeout(300)
def test_tightest_curve_asked_for_the_highest_speed_aligns_from_the_first_sweep() -> None:
    """2 kN/m, where the tip's path cannot read the normal (the surface's give moves the contact along it), asked
    for 0.1 m/s with 5 ms: at the sweep's start no curvature is learnt to lead the wrench filter's lag, and with the
    filter at its sliding 50 ms there the tool fell 5.1 deg behind the normal."""
    r = _run(surface="cylinder", radius_m=0.1, stiffness_n_per_m=2000.0, delay_ms=5.0, speed_m_s=0.1, hold_s=0.5,
             stroke_m=0.06)
    assert r["contact_losses"] == 0
    assert passed(r), _failures(r)
