"""The 1 kHz loop in a process of its own, through its shared-memory mailboxes."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import outlives, process_running

from touchteleop.config import load_config
from touchteleop.control.controller import ControlOutput
from touchteleop.robot.mailbox import COMMAND, MODES, PHASES, STATE, Layout, Mailbox, StateRing
from touchteleop.robot.process import ArmProcess, LoopWriter
from touchteleop.robot.twin import ArmTwin


def test_mailbox_is_consistent_and_latest_wins() -> None:
    box = Mailbox(COMMAND)
    assert box.read() is None
    v = np.zeros(COMMAND.size)
    for i in range(3):
        v[COMMAND["target"]] = (i, -i)
        box.write(v)
    got = box.read()
    assert list(got[COMMAND["target"]]) == [2.0, -2.0] and got[0] == 6.0


def test_the_state_ring_gives_every_block_in_order_and_counts_the_ones_it_lost() -> None:
    ring = StateRing(Layout(("k", 1)), slots=8)
    v = np.zeros(2)

    def write(ks) -> None:
        for k in ks:
            v[1] = k
            ring.write(v)

    assert len(ring.read_new()) == 0 and ring.latest() is None
    write(range(5))
    assert list(ring.read_new()[:, 1]) == [0, 1, 2, 3, 4] and len(ring.read_new()) == 0
    write(range(5, 11))  # across the ring's end
    got = ring.read_new()
    assert list(got[:, 1]) == [5, 6, 7, 8, 9, 10] and list(got[:, 0]) == [6, 7, 8, 9, 10, 11] and ring.dropped == 0
    write(range(11, 31))  # a reader 20 behind on 8 slots: the newest 7 (the writer's next slot is not trusted)
    assert list(ring.read_new()[:, 1]) == list(range(24, 31)) and ring.dropped == 13
    assert ring.latest()[1] == 30


def _wait(arm: ArmProcess, done, timeout_s: float, what: str, command=None) -> np.ndarray:
    """Until ``done`` of the newest state; ``command`` (target, engaged) is sent at every look, as the
    console sends one every snapshot period (None: the console is silent)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if command is not None:
            arm.send(*command)
        st = arm.read()
        if st is not None and done(st):
            return st
        time.sleep(0.01)
    pytest.fail(f"not {what} within {timeout_s} s (last state: mode {st and MODES[int(st[STATE['mode']][0])]})")


def _true_force(s: np.ndarray) -> float:
    return s[STATE["true_force_n"]][0]


def test_simulated_arm_presses_from_its_own_process_and_lifts_when_the_console_falls_silent() -> None:
    cfg = load_config(None, ["loop.command_timeout_s=0.3"])
    arm = ArmProcess(cfg)
    try:
        st = _wait(arm, lambda s: s[STATE["has_output"]][0] == 1.0, 60, "running")
        tip0 = st[STATE["tip"]].copy()
        pressing = (tip0[:2], True)

        def regulating(s: np.ndarray) -> bool:
            return MODES[int(s[STATE["mode"]][0])].value == "contact" and \
                PHASES[int(s[STATE["phase"]][0])].value == "regulate" and s[STATE["t"]][0] > 0

        t_reg = _wait(arm, regulating, 120, "regulating", pressing)[STATE["t"]][0]
        # one arm second later (the arm's clock, not the wall's: a loaded machine runs it slower)
        st = _wait(arm, lambda s: s[STATE["t"]][0] > t_reg + 1.0, 120, "a second into regulation", pressing)
        assert abs(_true_force(st) - cfg.controller.force.target_n) < 0.5
        assert abs(st[STATE["k_est"]][0] - cfg.surface.stiffness_n_per_m) / cfg.surface.stiffness_n_per_m < 0.1
        # the console falls silent (hung, or its follow thread died): the loop lifts the tool by itself
        _wait(arm, lambda s: _true_force(s) == 0.0, 60, "lifted after the console fell silent")
        _wait(arm, lambda s: _true_force(s) > 2.0, 120, "pressing again once the console speaks", pressing)
        released = (tip0[:2], False)  # released: the force ramps off and the tool lifts
        _wait(arm, lambda s: _true_force(s) == 0.0, 60, "lifted", released)
    finally:
        arm.stop()
    assert not arm.alive()


def test_the_loop_stops_when_its_console_is_killed() -> None:
    script = ("import time\n"
              "from touchteleop.config import load_config\n"
              "from touchteleop.robot.process import ArmProcess\n"
              "arm = ArmProcess(load_config(None, []))\n"
              "print(arm.proc.pid, flush=True)\n"
              "time.sleep(600)\n")
    console = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        loop_pid = int(console.stdout.readline())
        assert process_running(loop_pid)
        assert not outlives(loop_pid, console), "the control loop outlived its console"  # it finds the console gone
    finally:
        console.kill()
        console.wait()


def test_an_unreachable_arm_is_refused_with_the_library_s_words() -> None:
    pytest.importorskip("pylibfranka")
    cfg = load_config(None, ["robot.kind=fr3", "robot.ip=127.0.0.1", "ft.url=franka://"])
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="FR3 at 127.0.0.1"):
        ArmProcess(cfg)
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize("curve_speed", [0.052, None])
def test_the_state_block_carries_the_controller_output_across(curve_speed) -> None:
    """What the loop's writer puts in the block is what the console's twin reads back (the curve governor's
    speed as an example of a field that may be absent)."""
    class Loop:
        controller, ready, fault = None, True, None

    class Stats:
        ticks = late_ticks = 0
        success_rate = worst_period_s = 1.0

    out = ControlOutput(tau_nm=np.arange(7.0), tip_pos_m=np.array([0.4, 0.0, 0.02]), tip_rot=np.eye(3),
                        ref_pos_m=np.array([0.41, 0.0, 0.02]), mode="contact", phase="regulate", normal_force_n=5.0,
                        target_force_n=5.0, in_contact=True, tilt_deg=1.5, k_est_n_per_m=3000.0,
                        curve_speed_m_s=curve_speed)
    writer = LoopWriter(StateRing(STATE, slots=4))
    writer.publish(Loop(), None, out, Stats(), None)
    back = ArmTwin._output(writer.ring.latest())
    assert back.curve_speed_m_s == curve_speed
    assert (back.mode, back.phase, back.tilt_deg, back.k_est_n_per_m) == ("contact", "regulate", 1.5, 3000.0)
