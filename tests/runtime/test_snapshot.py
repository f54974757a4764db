"""The typed state snapshot: filled in place on the hot path, read as a copy or in its wire form."""

from __future__ import annotations

import time

import numpy as np
import pytest

from touchteleop.config import load_config
from touchteleop.runtime import SNAPSHOT_EVERY_STEPS, Runtime
from touchteleop.runtime.snapshot import RealTimeFactor, SnapshotRing, StateSnapshot

WIRE_KEYS = ["t", "ee", "ref", "target", "normal_force", "sim_contact_force", "wrench", "mode", "fault", "phase",
             "target_force", "contact", "k_est", "gains", "normal", "tilt_deg", "curve_speed", "safety", "safety_cause",
             "safety_for_s", "consent", "consent_cause", "operator", "seq", "rtf", "tau", "trial"]


@pytest.fixture(scope="module")
def runtime():
    rt = Runtime(load_config(None, ["record.trials=false"]), headless=True)
    rt.supervisor.operator_seen(time.monotonic() + 3600.0)  # attended throughout
    return rt


def test_the_control_loop_fills_the_ring_in_place(runtime):
    slots = list(runtime._ring._slots)
    arrays = [(s.ee_m, s.wrench, s.tau_nm, s.q_rad) for s in slots]
    first = runtime.snapshot().id
    runtime.step(3 * SNAPSHOT_EVERY_STEPS * len(slots) // 2)  # the ring turns over at least once
    assert runtime._ring._slots == slots and all(
        (s.ee_m, s.wrench, s.tau_nm, s.q_rad) == a for s, a in zip(slots, arrays))
    latest = runtime._ring.latest
    assert any(latest is s for s in slots) and latest.id > first + len(slots)
    assert runtime._ring.find(latest.id) is latest and runtime._ring.find(latest.id - len(slots)) is None


def test_the_wire_form_is_the_documented_state(runtime):
    runtime.step(200)
    wire = runtime.state()
    assert list(wire) == WIRE_KEYS
    snap = runtime.snapshot()
    assert wire["t"] == round(snap.t_s, 4) and wire["ee"] == [round(float(x), 5) for x in snap.ee_m]
    assert wire["safety"] == "attended" and len(wire["tau"]) == 7 and wire["normal"] == [
        round(float(x), 4) for x in snap.normal]


def test_a_copy_is_independent_of_the_ring(runtime):
    copy = runtime.snapshot()
    kept = copy.ee_m.copy()
    runtime.step(50)
    assert np.array_equal(copy.ee_m, kept) and copy.id < runtime.snapshot().id


def test_ring_find_and_publish():
    ring = SnapshotRing(4, 7)
    for _ in range(6):
        snap = ring.next()
        snap.id = ring.next_id
        ring.publish(snap)
    assert ring.latest.id == 6 and ring.find(6) is ring.latest and ring.find(2) is None and ring.find(3) is not None
    assert StateSnapshot(7).to_wire()["tau"] is None  # no control step yet


def test_real_time_factor_over_its_window():
    rtf = RealTimeFactor(4)
    assert rtf.add(0.0, 0.0) == 1.0
    for k in range(1, 10):
        value = rtf.add(float(k), 0.5 * k)  # half real time
    assert value == pytest.approx(0.5)
