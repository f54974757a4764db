"""The normal loop's stability bound: the model is the controller's own loop, and the gains respect it."""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from touchteleop.config import load_config
from touchteleop.control.admittance import NormalAdmittance
from touchteleop.control.bound import LoopTiming, Margin, closed_loop_matrix, holds_margin, spectral_radius
from touchteleop.control.filters import LowPass
from touchteleop.control.gains import GainSchedule, margins

DT = 0.001
MASS_KG = 5.7  # about the model's apparent mass along the normal at the home posture


def _timing(delay_s: float = 0.005) -> LoopTiming:
    return LoopTiming.from_seconds(DT, delay_s, 1.0 / (2.0 * math.pi * 100.0))


def _schedule() -> GainSchedule:
    return GainSchedule(load_config().controller.force, MASS_KG, _timing())


def test_the_loop_matrix_steps_like_the_controller_code() -> None:
    """Iterating the matrix matches the real admittance, wrench filter and a delay line on a spring."""
    cfg = load_config().controller.force
    k, timing = 20000.0, _timing(0.003)
    g = _schedule().for_stiffness(k, MASS_KG)
    adm, filt = NormalAdmittance(g, cfg), LowPass(timing.wrench_filter_s, DT)
    filt.reset(0.0)
    line: deque[float] = deque([0.0] * (timing.delay_steps + 1), maxlen=timing.delay_steps + 1)
    x, xd = 2e-5, 0.0  # 0.4 N off the steady press
    a = closed_loop_matrix(g, k, MASS_KG, timing)
    state = np.zeros(a.shape[0])
    state[0] = x
    forces = []
    for _ in range(600):
        f_n = float(filt(line[0]))
        adm.step_force(-f_n, DT)
        f_pd = adm.pd_force(x, xd)
        line.append(k * x)
        xd += DT * (f_pd - k * x) / MASS_KG
        x += DT * xd
        forces.append(k * x)
        state = a @ state
        assert state[0] * k == pytest.approx(forces[-1], abs=1e-9)
    assert max(abs(f) for f in forces[-50:]) < 0.1  # and it settles


def test_the_bound_grows_with_stiffness_and_with_delay() -> None:
    s = _schedule()
    ba = [s.for_stiffness(k, MASS_KG).ba_ns_per_m for k in (300.0, 3000.0, 30000.0, 50000.0)]
    assert ba == sorted(ba) and ba[-1] > 20 * ba[0]
    cfg = load_config().controller.force
    fast = GainSchedule(cfg, MASS_KG, _timing(0.0)).for_stiffness(30000.0, MASS_KG).ba_ns_per_m
    assert fast < 0.8 * s.for_stiffness(30000.0, MASS_KG).ba_ns_per_m


def test_prior_gains_hold_the_stiffest_surface_with_the_slowest_sensor() -> None:
    """The first touch respects the bound everywhere; gains for 3 kN/m alone would not hold 50 kN/m."""
    cfg = load_config().controller.force
    s = _schedule()
    stiffest = np.array([cfg.prior_stiffness_max_n_per_m])
    masses = (MASS_KG, cfg.mass_margin * MASS_KG)
    assert holds_margin(s.prior, np.geomspace(cfg.prior_stiffness_min_n_per_m, stiffest[0], 12), masses, _timing(),
                        margins(cfg))
    nominal = s.for_stiffness(cfg.nominal_stiffness_n_per_m, MASS_KG)
    assert not holds_margin(nominal, stiffest, masses, _timing(), (Margin(1.0, 0.0),))
    undamped = closed_loop_matrix(nominal, float(stiffest[0]), cfg.mass_margin * MASS_KG, _timing())
    assert spectral_radius(undamped) > 1.0  # on an undamped 50 kN/m surface those gains oscillate


def test_gains_after_estimation_hold_their_stiffness_band() -> None:
    cfg = load_config().controller.force
    s = _schedule()
    for k in (500.0, 7000.0, 45000.0):
        g = s.for_stiffness(k, MASS_KG)
        band = np.geomspace(k / (1 + cfg.estimate_error), min(k * (1 + cfg.estimate_error), 50000.0), 4)
        assert holds_margin(g, band, (MASS_KG, cfg.mass_margin * MASS_KG), _timing(), margins(cfg)), k
        assert g.ba_ns_per_m < s.prior.ba_ns_per_m or k > 40000.0


@pytest.mark.parametrize("override, word", [("sensor.delay_ms=6", "sensing_delay_max_s"),
                                            ("controller.force.prior_stiffness_max_n_per_m=20000", "prior_stiffness")])
def test_the_config_refuses_what_the_bound_does_not_cover(override: str, word: str) -> None:
    extra = ["surface.stiffness_n_per_m=30000"] if "prior" in override else []
    with pytest.raises(ValueError, match=word):
        load_config(None, [override] + extra)
    load_config(None, ["sensor.delay_ms=5"])  # the design delay itself is accepted
