"""Small 3-vector helpers for the 1 kHz path: ``numpy.cross`` costs ~10 us a call on 3-vectors
(axis handling for the general case), the written-out product well under one."""

from __future__ import annotations

import math

import numpy as np


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for two 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def rotation_onto(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """The rotation vector that turns unit vector a onto unit vector b about an axis across both (so a
    tool axis keeps its yaw), and its angle (rad); zero when they are parallel."""
    cross = cross3(a, b)
    sin_angle = float(np.linalg.norm(cross))
    angle = math.asin(min(sin_angle, 1.0))
    return (cross / sin_angle * angle if sin_angle > 0.0 else np.zeros(3)), angle
