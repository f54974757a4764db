"""Adaptive stiffness: the surface's normal stiffness from a force ramp at first contact.

While the force target ramps 1 -> 10 N, samples (F_i, delta_i) of the measured normal force
(N) and the indentation delta = z - z(t0) (m, along the pressing direction from the depth at
first contact) are split by force into bands [1, 3], (3, 7], (7, 10] N. In each band a
RANSAC line with intercept, F = k_j delta + b_j, is fitted (the intercept absorbs an error in
the contact point t0 and a lagging force reading), with an inlier threshold scaled to the
measured force noise; the band slope k_j (N/m) is the least-squares slope of its inliers,
fitted with the indentation rate as a further regressor (F = k delta + c delta_dot + b): at the
ramp's start the indentation accelerates and the surface's damping (and the force reading's
lag) add a growing c delta_dot, which a line reads as stiffness (measured on 500 N/m: the
first band +55 %, the others within 4 %).
The bands are combined as k_est = sum_j w_j k_j / sum_j w_j over the bands that had enough
samples over enough of their force width (w = 0.25 / 0.5 / 0.25 by default). The second
condition matters on soft surfaces: the prior gains hold the stiffest surface's stability bound,
so on 300 N/m the force loop's time constant is ~2 s and the force lags the 1 s ramp by several
newtons; the ramp ends with the force at ~7 N, and the top band's slope over its last 0.3 N is
the surface's damping and mass under an accelerating indentation, not its stiffness (read
+57 %, which put k_est 20 % high).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.random import default_rng  # at import: numpy loads it lazily, 13 ms inside a period otherwise

from ..config import EstimatorConfig


class EstimationError(RuntimeError):
    """Not enough usable samples to estimate a stiffness."""


@dataclass(frozen=True)
class StiffnessEstimate:
    stiffness_n_per_m: float
    band_stiffness_n_per_m: tuple[float | None, ...]  # None where a band had too few samples
    band_inliers: tuple[int, ...]
    samples: int


def _line_fit(delta: np.ndarray, force: np.ndarray, rate: np.ndarray | None = None) -> float:
    """Least-squares slope k of F = k delta + b (+ c delta_dot when ``rate`` is given), N/m."""
    cols = [delta, np.ones_like(delta)]
    if rate is not None and np.ptp(rate) > 1e-3 * float(np.abs(rate).max()):  # a constant rate is the intercept
        cols.append((rate - rate.mean()) * (np.ptp(delta) / np.ptp(rate)))  # scaled like delta, for conditioning
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), force, rcond=None)
    return float(coef[0])


def ransac_slope(delta: np.ndarray, force: np.ndarray, threshold_n: float, iters: int,
                 rng: np.random.Generator, rate: np.ndarray | None = None) -> tuple[float, int]:
    """RANSAC line with intercept through (delta, force); returns (slope N/m, inlier count).

    The inliers' final fit also takes the indentation rate ``rate`` (m/s) as a regressor when
    given: the surface's damping and the reading's lag add c delta_dot to the force.
    """
    n = len(delta)
    best = np.ones(n, dtype=bool)
    best_count = 0
    for _ in range(iters):
        i, j = rng.choice(n, size=2, replace=False)
        if delta[i] == delta[j]:
            continue
        k = (force[j] - force[i]) / (delta[j] - delta[i])
        inliers = np.abs(force - (force[i] + k * (delta - delta[i]))) <= threshold_n
        count = int(inliers.sum())
        if count > best_count:
            best, best_count = inliers, count
    if best_count < 2 or np.ptp(delta[best]) == 0.0:
        best = np.ones(n, dtype=bool)
    k = _line_fit(delta[best], force[best], None if rate is None else rate[best])
    return k, int(best.sum())


class StiffnessEstimator:
    """Collects ramp samples at ``sample_hz`` and turns them into k_est."""

    def __init__(self, cfg: EstimatorConfig) -> None:
        if len(cfg.weights) != len(cfg.bands_n) - 1:
            raise ValueError("estimator needs one weight per force band")
        if list(cfg.bands_n) != sorted(cfg.bands_n):
            raise ValueError("estimator force bands must be increasing")
        self.cfg = cfg
        self.period_s = 1.0 / cfg.sample_hz
        self._rng = default_rng(cfg.seed)
        self._time: list[float] = []
        self._force: list[float] = []
        self._delta: list[float] = []
        self._next_t = 0.0

    def reset(self) -> None:
        self._time.clear()
        self._force.clear()
        self._delta.clear()
        self._next_t = 0.0

    def add(self, t_s: float, force_n: float, indentation_m: float) -> None:
        """Offer one sample; kept if a sample period has passed since the last one."""
        if t_s + 1e-9 < self._next_t:
            return
        self._next_t = t_s + self.period_s
        self._time.append(t_s)
        self._force.append(force_n)
        self._delta.append(indentation_m)

    @property
    def samples(self) -> int:
        return len(self._force)

    def estimate(self, force_noise_std_n: float) -> StiffnessEstimate:
        """Band-wise RANSAC slopes and their weighted mean; raises EstimationError if none."""
        c = self.cfg
        force = np.asarray(self._force)
        delta = np.asarray(self._delta)
        rate = np.gradient(delta, np.asarray(self._time)) if c.rate_term and len(delta) > 1 else None
        threshold = max(c.ransac_threshold_n, c.ransac_noise_factor * force_noise_std_n)
        slopes: list[float | None] = []
        inliers: list[int] = []
        for j in range(len(c.weights)):
            lo, hi = c.bands_n[j], c.bands_n[j + 1]
            sel = (force > lo) & (force <= hi) if j else (force >= lo) & (force <= hi)
            if sel.sum() < c.min_samples or np.ptp(delta[sel]) == 0.0 \
                    or np.ptp(force[sel]) < c.min_band_span * (hi - lo):
                slopes.append(None)
                inliers.append(0)
                continue
            k, count = ransac_slope(delta[sel], force[sel], threshold, c.ransac_iters, self._rng,
                                    None if rate is None else rate[sel])
            slopes.append(k if k > 0.0 else None)
            inliers.append(count if k > 0.0 else 0)
        used = [(w, k) for w, k in zip(c.weights, slopes) if k is not None]
        if not used:
            raise EstimationError(f"no force band had {c.min_samples} usable samples ({len(force)} taken)")
        k_est = sum(w * k for w, k in used) / sum(w for w, _ in used)
        return StiffnessEstimate(float(k_est), tuple(slopes), tuple(inliers), len(force))
