"""The one reference limiter: speed and acceleration bounded, braking onto the target, then the filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from touchteleop.config import Config
from touchteleop.control.reference import ReferenceLimiter, TangentialReference


@pytest.fixture(scope="module")
def cfg():
    return Config()


def limiter(cfg, start) -> ReferenceLimiter:
    c = cfg.controller
    return ReferenceLimiter(c.ref_speed_max_m_s, c.ref_accel_max_m_s2, np.array(start))


def _run_limiter(cfg, start, targets, dt_s=0.001, steps=2000):
    """Step the limiter; ``targets`` maps a step index to a new target. Returns positions."""
    lim = limiter(cfg, start)
    target = np.array(targets[0])
    out = [lim.pos.copy()]
    for i in range(steps):
        target = np.array(targets.get(i, target))
        out.append(lim.step(target, dt_s).copy())
    return np.array(out), lim


def test_limiter_respects_speed_and_acceleration_and_arrives_exactly(cfg):
    dt = 0.001
    v_max, a_max = cfg.controller.ref_speed_max_m_s, cfg.controller.ref_accel_max_m_s2
    start, goal = np.array([0.40, -0.05]), np.array([0.46, 0.03])  # 100 mm
    pos, lim = _run_limiter(cfg, start, {0: goal}, dt)
    vel = np.diff(pos, axis=0) / dt
    acc = np.diff(np.vstack([np.zeros(2), vel, np.zeros(2)]), axis=0) / dt  # starts and ends at rest
    assert np.linalg.norm(vel, axis=1).max() <= v_max * (1 + 1e-9)
    assert np.linalg.norm(acc, axis=1).max() <= a_max * (1 + 1e-6)
    assert np.array_equal(pos[-1], goal) and np.array_equal(lim.vel, np.zeros(2))
    # no overshoot: the distance to the goal never grows, and the path stays on the segment
    dist = np.linalg.norm(pos - goal, axis=1)
    assert np.all(np.diff(dist) <= 1e-15)
    along = (pos - start) @ (goal - start) / np.linalg.norm(goal - start) ** 2
    assert along.min() >= 0.0 and along.max() <= 1.0
    # it cannot be faster than the limits allow: accelerate, cruise, brake (1.05 s for 100 mm)
    arrive_step = int(np.argmax(dist == 0.0))
    t_min = 0.1 / v_max + v_max / a_max
    assert t_min - 2 * dt <= arrive_step * dt <= t_min + 0.05


def test_limiter_short_move_never_reaches_v_max_and_still_arrives(cfg):
    dt = 0.001
    goal = np.array([0.442, 0.0])
    pos, lim = _run_limiter(cfg, [0.44, 0.0], {0: goal}, dt, steps=500)
    vel = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
    assert vel.max() <= math.sqrt(cfg.controller.ref_accel_max_m_s2 * 0.002) * 1.01  # triangular profile peak
    assert np.array_equal(pos[-1], goal)
    assert np.all(pos[:, 0] <= goal[0])


def test_limiter_reversal_respects_acceleration(cfg):
    """The target jumps back while moving at full speed: the reference brakes at a_max."""
    dt = 0.001
    a_max = cfg.controller.ref_accel_max_m_s2
    start = np.array([0.40, 0.0])
    pos, lim = _run_limiter(cfg, start, {0: [0.55, 0.0], 300: [0.40, 0.0]}, dt, steps=3000)
    vel = np.diff(pos, axis=0) / dt
    acc = np.diff(np.vstack([np.zeros(2), vel, np.zeros(2)]), axis=0) / dt
    assert np.linalg.norm(acc, axis=1).max() <= a_max * (1 + 1e-6)
    assert np.linalg.norm(vel, axis=1).max() <= cfg.controller.ref_speed_max_m_s * (1 + 1e-9)
    assert np.array_equal(pos[-1], start)


def test_limiter_holds_still_on_its_target(cfg):
    lim = limiter(cfg, [0.44, 0.0])
    for _ in range(10):
        assert np.array_equal(lim.step(np.array([0.44, 0.0]), 0.001), [0.44, 0.0])


def test_the_tangential_reference_is_the_limiter_then_the_filter(cfg):
    dt = cfg.sim.timestep_s
    ref = TangentialReference(cfg.controller, np.array([0.44, 0.0]), dt)
    lim = limiter(cfg, [0.44, 0.0])
    goal = np.array([0.46, 0.0])
    out = [ref.step(goal).copy() for _ in range(1500)]
    assert np.array_equal(ref.position_xy_m, goal) and np.allclose(out[-1], goal, atol=1e-6)
    lagged = [lim.step(goal, dt)[0] for _ in range(50)]
    assert all(o[0] <= p + 1e-12 for o, p in zip(out[:50], lagged))  # the filter only ever lags
    with pytest.raises(ValueError):
        ReferenceLimiter(0.0, 1.0, np.zeros(2))


def test_a_lower_speed_limit_is_kept_and_the_reference_still_arrives(cfg):
    """The curve governor lowers the speed limit mid-move: the reference slows at the acceleration
    limit, never passes the lower limit once slowed, and still stops on its target."""
    dt = 0.001
    c = cfg.controller
    lim = limiter(cfg, [0.40, 0.0])
    goal = np.array([0.50, 0.0])
    slow = 0.5 * c.ref_speed_max_m_s
    pos = [lim.pos.copy()]
    for i in range(3000):
        pos.append(lim.step(goal, dt, slow if i >= 300 else None).copy())
    pos = np.array(pos)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
    acc = np.abs(np.diff(speed)) / dt
    assert speed[:300].max() == pytest.approx(c.ref_speed_max_m_s)
    braked = 300 + int(math.ceil((c.ref_speed_max_m_s - slow) / (c.ref_accel_max_m_s2 * dt)))
    assert speed[braked:].max() <= slow * (1 + 1e-9)
    assert acc.max() <= c.ref_accel_max_m_s2 * (1 + 1e-6)
    assert np.array_equal(pos[-1], goal)
    back = np.array([lim.step(np.array([0.40, 0.0]), dt, 10 * c.ref_speed_max_m_s).copy() for _ in range(2000)])
    assert np.linalg.norm(np.diff(back, axis=0), axis=1).max() / dt <= c.ref_speed_max_m_s * (1 + 1e-9)  # never above


def test_a_lower_acceleration_limit_holds_through_a_turn_round_and_the_reference_still_arrives(cfg):
    """On a curve the governor lowers the acceleration: the reference speeds up, brakes and turns round at
    it, still stops on its target without passing it, and is never above the configured limit."""
    dt = 0.001
    c = cfg.controller
    gentle = 0.1 * c.ref_accel_max_m_s2
    lim = limiter(cfg, [0.40, 0.0])
    pos = [lim.pos.copy()]
    for i in range(4000):
        goal = np.array([0.45 if i < 500 else 0.40, 0.0])  # out, then back before it got there
        pos.append(lim.step(goal, dt, None, gentle).copy())
    pos = np.array(pos)
    vel = np.diff(pos, axis=0) / dt
    acc = np.linalg.norm(np.diff(np.vstack([np.zeros(2), vel, np.zeros(2)]), axis=0), axis=1) / dt
    assert acc.max() <= gentle * (1 + 1e-6)
    assert vel[:, 0].max() > 0.0 > vel[:, 0].min()  # it did turn round
    assert pos[:, 0].max() < 0.45 and pos[:, 0].min() >= 0.40 and np.array_equal(pos[-1], [0.40, 0.0])
    back = [lim.step(np.array([0.45, 0.0]), dt, None, 10 * c.ref_accel_max_m_s2).copy() for _ in range(100)]
    acc = np.abs(np.diff(np.diff(np.array(back)[:, 0]))) / dt**2
    assert acc.max() <= c.ref_accel_max_m_s2 * (1 + 1e-6)  # never above the configured limit


def test_the_reference_reports_its_heading_and_arrival(cfg):
    ref = TangentialReference(cfg.controller, np.array([0.44, 0.0]), cfg.sim.timestep_s)
    goal = np.array([0.44, 0.01])
    assert np.allclose(ref.heading(goal), [0.0, 1.0]) and not ref.arrived(goal)
    for _ in range(400):
        ref.step(goal)
    assert ref.arrived(goal) and not ref.heading(goal).any()
