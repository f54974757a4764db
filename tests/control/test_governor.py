"""The curve governor: the reference's speed on a curve, from the surface lock's learnt curvature."""

from __future__ import annotations

import math

import numpy as np
import pytest

from touchteleop.check.episode import Scenario, new_episode, sweep_direction
from touchteleop.config import Config
from touchteleop.control.governor import CurveGovernor, CurveLimit

X = np.array([1.0, 0.0])


@pytest.fixture()
def cfg() -> Config:
    return Config()


def turn_per_m(curvature_per_m: float) -> np.ndarray:
    """A cylinder along world y: sliding along x turns the normal about y at curvature x v."""
    k = np.zeros((3, 3))
    k[1, 0] = curvature_per_m
    return k


def test_an_unknown_surface_is_taken_to_curve_as_tightly_as_specified(cfg: Config) -> None:
    c = cfg.controller
    gov = CurveGovernor(c)
    gov.start(0.0)
    limit = gov.step(turn_per_m(0.0), X, 0.0).speed_m_s
    assert limit == pytest.approx(math.radians(c.curve_turn_max_deg_s) * c.curve_radius_min_m)
    learnt = 4.0 / math.sqrt(c.align.sliding_integral_1_s2)
    assert gov.step(turn_per_m(0.0), X, 0.99 * learnt).speed_m_s == pytest.approx(limit)
    assert gov.step(turn_per_m(0.0), X, learnt).speed_m_s is None  # learnt flat: the configured limit


def test_a_learnt_curve_limits_the_speed_to_the_lock_turn_rate(cfg: Config) -> None:
    c = cfg.controller
    gov = CurveGovernor(c)
    gov.start(0.0)
    limit = gov.step(turn_per_m(12.0), X, 10.0).speed_m_s
    assert limit * 12.0 == pytest.approx(math.radians(c.curve_turn_max_deg_s))
    assert gov.step(turn_per_m(12.0), -X, 10.0).speed_m_s == pytest.approx(limit)  # either way along it
    assert gov.step(turn_per_m(12.0), np.array([0.0, 1.0]), 10.0).speed_m_s == pytest.approx(limit)  # held
    gentle = math.radians(c.curve_turn_max_deg_s) / c.ref_speed_max_m_s * 0.9
    gov.start(10.0)
    assert gov.step(turn_per_m(12.0), np.array([0.0, 1.0]), 20.0).speed_m_s is None  # along the axis: straight
    assert gov.step(turn_per_m(gentle), X, 20.0).speed_m_s is None  # a gentle curve: not slowed


def test_the_largest_curvature_of_a_contact_is_kept_until_the_next(cfg: Config) -> None:
    """The learnt curvature dips while the lock falls behind; a limit that followed it sped the tool up into
    a lost contact (0.1 m cylinder at 0.1 m/s, 50 kN/m)."""
    gov = CurveGovernor(cfg.controller)
    gov.start(0.0)
    tight = gov.step(turn_per_m(10.0), X, 5.0).speed_m_s
    assert gov.step(turn_per_m(8.0), X, 6.0).speed_m_s == pytest.approx(tight)
    gov.start(6.0)
    assert gov.step(turn_per_m(8.0), X, 16.0).speed_m_s == pytest.approx(tight * 10.0 / 8.0)


def test_a_curve_limits_the_acceleration_to_the_lock_turn_acceleration(cfg: Config) -> None:
    """The learnt curvature holds the acceleration to turn_accel_max / kappa; the unknown curve at a contact's
    start does not (a gentle start cost flat ground), and a gentle curve leaves the configured limit."""
    c = cfg.controller
    turn_accel = math.radians(c.curve_turn_accel_max_deg_s2)
    gov = CurveGovernor(c)
    gov.start(0.0)
    assert gov.step(turn_per_m(0.0), X, 0.0).accel_m_s2 is None
    assert gov.step(turn_per_m(5.0), X, 0.0).accel_m_s2 == pytest.approx(turn_accel / 5.0)
    assert gov.step(turn_per_m(5.0), X, 10.0).accel_m_s2 == pytest.approx(turn_accel / 5.0)
    gov.start(10.0)
    gentle = turn_accel / c.ref_accel_max_m_s2 * 0.9
    assert gov.step(turn_per_m(gentle), X, 20.0).accel_m_s2 is None


def test_the_governor_can_be_switched_off(cfg: Config) -> None:
    cfg.controller.curve_turn_max_deg_s = 0.0
    cfg.controller.curve_turn_accel_max_deg_s2 = 0.0
    gov = CurveGovernor(cfg.controller)
    gov.start(0.0)
    assert gov.step(turn_per_m(50.0), X, 0.0) == CurveLimit()


def test_the_controller_reports_when_it_holds_the_reference_back() -> None:
    """On the 0.1 m cylinder, dragged at 0.1 m/s from the touch point: the output says the reference is held
    to the governor's speed (the console shows it), the reference never goes faster while the curve is still
    unknown nor while it is held, and off the surface nothing is reported."""
    sc = Scenario(surface="cylinder", radius_m=0.1, stiffness_n_per_m=2000.0, speed_m_s=0.1)
    ep = new_episode(sc.config(), "adaptive")
    assert ep.step().curve_speed_m_s is None  # free
    while ep.phase != "regulate":
        ep.step()
    geo = ep.robot.scene.surface
    start = ep.ref_xy.copy()
    ep.ref_xy = start - 0.05 * sweep_direction(geo)
    held, speeds, learning = [], [], []
    gov, lock = ep.controller.governor, ep.controller.alignment
    for _ in range(800):
        out = ep.step()
        held.append(out.curve_speed_m_s)
        speeds.append(ep.controller.reference.speed_m_s)
        learning.append(gov.unknown(lock.sliding_s))
    limits = [h for h in held if h is not None]
    assert len(limits) > 200, "held back for most of the drag"
    assert max(s for s, unknown in zip(speeds, learning) if unknown) <= max(limits) * (1 + 1e-9) < 0.1
    assert all(s <= h * (1 + 1e-9) for s, h in zip(speeds, held) if h is not None)
