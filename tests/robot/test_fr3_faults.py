"""The FR3 backend through a fake at pylibfranka's API level over the simulated arm, faults injected.

Every fault ends with the force off and the tool lifted (sensor faults: the arm runs on and
lifts) or the arm stopped (its own faults: no command until re-armed, then the move home lifts
the tool), with the robot's own text; nothing hangs (every wait is bounded in periods).
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

import numpy as np
import pytest
from fake_pylibfranka import (
    FakeArm,
    inject_communication_violation,
    inject_reflex,
    make_pylibfranka,
    press_user_stop,
    release_user_stop,
)

from touchteleop.config import load_config
from touchteleop.control import controller as controller_module
from touchteleop.control.controller import home_configuration
from touchteleop.control.model import ArmModel
from touchteleop.robot.fr3 import Fr3Robot, tool_load
from touchteleop.robot.interface import FaultKind
from touchteleop.robot.loop import RobotLoop
from touchteleop.sensors.netft import NetFT
from touchteleop.standin.netft_server import NetFTServer

MAX_PERIODS = 12000  # 12 s of arm time: every wait below is bounded by it


class Rig:
    """FR3 backend + fake arm + a Net F/T server fed from the plant's F/T site, driven by RobotLoop."""

    def __init__(self, q_offset_rad: np.ndarray | None = None, **overrides: object) -> None:
        sets = ["robot.kind=fr3", "robot.ip=127.0.0.1", "ft.stale_ms=100"] + [f"{k}={v}" for k, v in overrides.items()]
        self.cfg = load_config(None, sets)
        model = ArmModel(self.cfg)
        self.q_home = home_configuration(self.cfg, model)
        q0 = self.q_home + (q_offset_rad if q_offset_rad is not None else 0.0)
        self.arm = FakeArm(self.cfg, q0)
        self.server = NetFTServer("127.0.0.1", 0, 1e6, 1e6)
        self.arm.on_period = lambda sim: self.server.publish(sim.read().wrench_sensor)
        ft = self.cfg.ft.model_copy(update={"url": f"netft://127.0.0.1:{self.server.port}",
                                            "calibration_url": self.server.calibration_url})
        self.server.publish(self.arm.sim.read().wrench_sensor)
        sensor = NetFT(ft.url, ft)
        with self._streaming():
            sensor.start()
            sensor.start = lambda: None  # the backend starts its sensor: this one already streams
            self.robot = Fr3Robot(self.cfg, sensor, make_pylibfranka(self.arm))
            self.loop = RobotLoop(self.cfg, self.robot, ArmModel(self.cfg, robot_adds_gravity=True), self.q_home)
        self.ref_xy = self.robot_tip()[:2].copy()

    @contextlib.contextmanager
    def _streaming(self) -> Iterator[None]:
        """The sensor streams on its own while the rig is built, as a real one does; after that the fake arm
        feeds it once a period."""
        stop = threading.Event()

        def feed() -> None:
            while not stop.wait(0.002):
                self.server.publish(self.arm.sim.read().wrench_sensor)

        t = threading.Thread(target=feed, daemon=True)
        t.start()
        try:
            yield
        finally:
            stop.set()
            t.join()

    def robot_tip(self) -> np.ndarray:
        return self.arm.sim.true_tip_pos()

    def run_until(self, done, what: str, periods: int = MAX_PERIODS) -> None:
        for _ in range(periods):
            self.loop.tick(self.ref_xy)
            if done():
                return
        pytest.fail(f"not {what} within {periods} periods (mode {self.mode()}, fault {self.loop.fault})")

    def mode(self) -> str:
        c = self.loop.controller
        return f"{c.mode.value}/{c.phase.value}" if c is not None else "homing"

    def in_contact(self) -> bool:
        return self.loop.ready and self.loop.controller.mode.value == "contact"

    def regulating(self) -> bool:
        c = self.loop.controller
        return self.loop.ready and c.mode.value == "contact" and c.phase.value == "regulate"

    def close(self) -> None:
        self.server.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def _lifted(rig: Rig) -> bool:
    hover = rig.cfg.surface.height_m + rig.cfg.controller.hover_height_m
    return rig.arm.sim.true_contact_force_n() == 0.0 and rig.robot_tip()[2] > hover - 0.002


def test_setup_load_limits_and_gravity(rig: Rig) -> None:
    """set_load carries the sensor and swab, the thresholds come from config, the realtime check is off on
    loopback only, the first torque starts from zero (the fake arm stops above 1000 N m/s)."""
    mass, com, inertia = rig.arm.load
    assert mass == pytest.approx(rig.cfg.tool.mass_kg + rig.cfg.robot.sensor_mass_kg)
    assert (mass, com, inertia) == tool_load(rig.cfg) and 0.0 < com[2] < 0.1
    assert rig.arm.collision[3] == list(rig.cfg.robot.collision_force_upper_n)
    assert rig.arm.realtime == "ignore" and not rig.robot.realtime_enforced
    assert rig.robot.adds_gravity and rig.robot.limits.q_lower_rad[5] == pytest.approx(0.5445)
    rig.loop.tick(rig.ref_xy)
    assert np.abs(rig.arm.prev_tau).max() <= 1.0 + 1e-9  # 1000 N m/s x 1 ms from zero
    rig.loop.engage()
    rig.run_until(rig.regulating, "regulating")
    for _ in range(800):  # the target comes down from the ramp's end to F* over profile_ramp_s
        rig.loop.tick(rig.ref_xy)
    assert rig.arm.max_rate_nm_s <= 1000.0 * 1.001
    assert abs(rig.arm.sim.true_contact_force_n() - rig.cfg.controller.force.target_n) < 0.5
    assert rig.robot.stats.ticks > 1000 and rig.robot.stats.success_rate == 1.0


def test_homing_from_elsewhere_then_control(monkeypatch: pytest.MonkeyPatch) -> None:
    """Force control starts inside a 1 ms period (after homing, after a re-arm): the gains it needs were
    solved when the loop was built (the table takes most of a second; a real arm stops after 20 ms)."""
    rig = Rig(q_offset_rad=np.array([0.25, -0.2, 0.1, 0.2, 0.0, -0.2, 0.3]))

    def solved_in_a_period(*args: object) -> None:
        raise AssertionError("a gain schedule solved inside a control period")

    monkeypatch.setattr(controller_module, "GainSchedule", solved_in_a_period)
    try:
        rig.run_until(lambda: rig.loop.ready, "home")
        assert np.abs(rig.arm.sim.read().q_rad - rig.q_home).max() <= rig.cfg.robot.home_tolerance_rad
        assert rig.arm.max_rate_nm_s <= 1000.0 * 1.001 and rig.loop.fault is None
        assert rig.loop.controller.gain_schedule is rig.loop.gains
        inject_reflex(rig.arm)
        rig.run_until(lambda: rig.loop.fault is not None, "faulted", 5)
        rig.loop.rearm()
        rig.run_until(lambda: rig.loop.ready, "home again")
        assert rig.loop.controller.gain_schedule is rig.loop.gains
    finally:
        rig.close()


@pytest.mark.parametrize("inject,kind,text", [
    (inject_reflex, FaultKind.REFLEX, '["cartesian_reflex"]'),
    (inject_communication_violation, FaultKind.COMMUNICATION, "communication_constraints_violation"),
])
def test_arm_faults_stop_then_rearm_lifts(rig: Rig, inject, kind: FaultKind, text: str) -> None:
    rig.loop.engage()
    rig.run_until(rig.in_contact, "in contact")
    inject(rig.arm)
    rig.run_until(lambda: rig.loop.fault is not None, "faulted", 5)
    assert rig.loop.fault.kind is kind and text in rig.loop.fault.message
    assert rig.loop.fault.message.startswith("libfranka: Move command aborted")
    periods = rig.arm.periods
    for _ in range(50):
        assert rig.loop.tick(rig.ref_xy) == (None, None)
    assert rig.arm.periods == periods  # stopped: nothing is commanded until the re-arm
    rig.loop.rearm()
    rig.run_until(lambda: _lifted(rig) and rig.loop.ready, "lifted and home")
    assert rig.arm.max_rate_nm_s <= 1000.0 * 1.001
    assert rig.robot.stats.faults[kind.value] == 1


def test_user_stop_refuses_recovery_until_released(rig: Rig) -> None:
    rig.loop.engage()
    rig.run_until(rig.in_contact, "in contact")
    press_user_stop(rig.arm)
    rig.run_until(lambda: rig.loop.fault is not None, "faulted", 5)
    assert rig.loop.fault.kind is FaultKind.USER_STOP and "User Stop pressed" in rig.loop.fault.message
    rig.loop.rearm()
    rig.loop.tick(rig.ref_xy)
    assert rig.loop.fault is not None and "Automatic Error Recovery command rejected" in rig.loop.fault.message
    release_user_stop(rig.arm)
    rig.loop.rearm()
    rig.run_until(lambda: _lifted(rig) and rig.loop.ready, "lifted and home")


def test_stale_sensor_lifts_while_the_arm_runs(rig: Rig) -> None:
    rig.loop.engage()
    rig.run_until(rig.regulating, "regulating")
    rig.server.paused = True
    rig.run_until(lambda: rig.loop.fault is not None, "faulted", 2000)
    assert rig.loop.fault.kind is FaultKind.SENSOR_STALE and "no sample for" in rig.loop.fault.message
    rig.run_until(lambda: _lifted(rig), "lifted", 2000)  # the arm ran on and lifted at lift speed
    assert rig.loop.controller.mode.value == "free"
    rig.server.paused = False
    rig.server.publish(rig.arm.sim.read().wrench_sensor)  # a sensor streams on by itself; the fake feeds per period
    rig.loop.rearm()
    rig.run_until(lambda: rig.loop.ready and rig.loop.fault is None, "recovered")


def test_saturated_sensor_lifts() -> None:
    """A real saturation: the estimation ramp (to 10 N) passes a 7 N range."""
    rig = Rig(**{"ft.saturation_force_n": 7.0})
    try:
        rig.loop.engage()
        rig.run_until(lambda: rig.loop.fault is not None, "faulted")
        assert rig.loop.fault.kind is FaultKind.SENSOR_SATURATED and "limit 7 N" in rig.loop.fault.message
        rig.run_until(lambda: _lifted(rig), "lifted", 2000)
        assert rig.arm.max_rate_nm_s <= 1000.0 * 1.001
    finally:
        rig.close()


def test_unreachable_arm_is_a_clear_error() -> None:
    cfg = load_config(None, ["robot.kind=fr3", "robot.ip=10.0.0.9"])
    arm = FakeArm(cfg, home_configuration(cfg, ArmModel(cfg)))
    with pytest.raises(Exception, match="FR3 at 10.0.0.9: libfranka: Connection to FCI failed"):
        Fr3Robot(cfg, sensor=None, lib=make_pylibfranka(arm))
    with pytest.raises(ValueError, match="--robot-ip"):
        Fr3Robot(load_config(None, ["robot.kind=fr3"]), sensor=None, lib=make_pylibfranka(arm))
