"""The supervisor: presence, hold, release and the e-stop latch, on a clock the test drives; and how the
runtime follows it (headless: exact ticks, no server)."""

from __future__ import annotations

import time

import pytest

from touchteleop.config import SafetyConfig, load_config
from touchteleop.runtime import SNAPSHOT_EVERY_STEPS, Runtime
from touchteleop.safety import SafetyMode, Supervisor

CFG = SafetyConfig()
TIMEOUT, RELEASE = CFG.heartbeat_timeout_s, CFG.unattended_release_s


def test_silence_holds_then_releases():
    sup = Supervisor(CFG)
    assert sup.evaluate(0.0) is SafetyMode.RELEASED  # nobody there yet
    sup.operator_seen(10.0)
    assert sup.evaluate(10.0 + TIMEOUT * 0.9) is SafetyMode.ATTENDED
    assert sup.evaluate(10.0 + TIMEOUT * 1.1) is SafetyMode.HOLD
    assert sup.evaluate(10.0 + TIMEOUT + RELEASE * 1.01) is SafetyMode.RELEASED


def test_gone_holds_at_once_and_releases_later():
    sup = Supervisor(CFG)
    sup.operator_seen(10.0)
    sup.operator_gone(10.05)
    assert sup.evaluate(10.05) is SafetyMode.HOLD
    assert sup.evaluate(10.05 + RELEASE * 0.99) is SafetyMode.HOLD
    assert sup.evaluate(10.05 + RELEASE * 1.01) is SafetyMode.RELEASED
    sup.operator_seen(20.0)  # back: attended again
    assert sup.evaluate(20.0) is SafetyMode.ATTENDED


def test_a_page_that_keeps_saying_it_is_hidden_is_still_released():
    sup = Supervisor(CFG)
    sup.operator_seen(10.0)
    for k in range(40):  # a hidden page beating visible=false every 0.1 s
        sup.operator_gone(10.0 + 0.1 * k)
    assert sup.evaluate(10.0 + RELEASE * 1.01) is SafetyMode.RELEASED


def test_a_late_goodbye_never_turns_a_release_back_into_a_hold():
    sup = Supervisor(CFG)
    sup.operator_seen(10.0)
    late = 10.0 + TIMEOUT + RELEASE + 5.0  # silent long enough to be released
    assert sup.evaluate(late) is SafetyMode.RELEASED
    sup.operator_gone(late)  # then the socket closes
    assert sup.evaluate(late) is SafetyMode.RELEASED


def test_the_estop_latches_over_presence_until_rearmed():
    sup = Supervisor(CFG)
    sup.operator_seen(10.0)
    sup.estop("test")
    assert sup.estopped and sup.evaluate(10.0) is SafetyMode.ESTOP
    sup.operator_seen(10.1)
    assert sup.evaluate(10.1) is SafetyMode.ESTOP
    sup.rearm()
    assert not sup.estopped and sup.evaluate(10.1) is SafetyMode.ATTENDED


@pytest.fixture
def runtime():
    return Runtime(load_config(None, ["record.trials=false"]), headless=True)


def test_the_mode_reads_estop_while_the_estop_is_pressed(runtime):
    runtime.supervisor.operator_seen(time.monotonic() + 3600.0)  # attended throughout
    runtime.step(10 * SNAPSHOT_EVERY_STEPS)
    assert runtime.state()["mode"] != "estop"
    runtime.supervisor.estop("test")
    runtime.step(2 * SNAPSHOT_EVERY_STEPS)
    st = runtime.state()
    assert st["safety"] == "estop" and st["mode"] == "estop"


# ----- presence judged on gaps ---------------------------------------------------------------

def beats(sup: Supervisor, t0: float, gaps: list[float]) -> float:
    t = t0
    for gap in gaps:
        t += gap
        sup.operator_beat(t)
    return t


def test_a_real_links_jitter_and_lost_beats_never_hold():
    """10 Hz beats over a link of 60 +- 40 ms with 2 % loss: the gaps, two lost in a row included,
    stay under the tolerance; the modes at every instant between beats are all attended."""
    import random

    rng = random.Random(1)
    sup = Supervisor(CFG)
    sup.operator_seen(0.0)
    t_sent, arrivals, last = 0.0, [], 0.0
    for k in range(3000):  # five minutes
        t_sent += CFG.heartbeat_period_s
        if rng.random() < 0.02 or k in (1500, 1501):  # and one double loss for sure
            continue
        last = max(last, t_sent + 0.06 + rng.uniform(-0.04, 0.04))  # in order, as over TCP
        arrivals.append(last)
    modes = set()
    for a, b in zip(arrivals, arrivals[1:]):
        sup.operator_beat(a)
        modes |= {sup.supervise(a + f * (b - a)) for f in (0.25, 0.5, 0.75, 0.999)}
    assert modes == {SafetyMode.ATTENDED}
    assert CFG.heartbeat_timeout_s <= sup.tolerance_s <= CFG.heartbeat_timeout_max_s


def test_a_silence_longer_than_the_link_ever_was_holds_then_releases_with_its_cause():
    sup = Supervisor(CFG)
    sup.operator_seen(0.0)
    t = beats(sup, 0.0, [0.1] * 50 + [0.3] + [0.1] * 20)  # the link once left a 0.3 s gap
    tolerance = sup.tolerance_s
    assert tolerance == pytest.approx(max(CFG.heartbeat_timeout_s, CFG.heartbeat_margin * 0.3))
    assert sup.supervise(t + 0.99 * tolerance) is SafetyMode.ATTENDED
    assert sup.supervise(t + 1.01 * tolerance) is SafetyMode.HOLD
    assert "link lost" in sup.episode.cause
    sup.allow_contact("test")
    assert sup.supervise(t + tolerance + 0.99 * RELEASE) is SafetyMode.HOLD and sup.contact_allowed
    assert sup.supervise(t + tolerance + 1.01 * RELEASE) is SafetyMode.RELEASED
    assert "absent" in sup.episode.cause and not sup.contact_allowed  # released: no pressing until asked


def test_the_tolerance_never_grows_past_its_cap():
    sup = Supervisor(CFG)
    sup.operator_seen(0.0)
    t = beats(sup, 0.0, [0.1, 0.9, 0.1, 0.95])  # a terrible link (each gap under the hold it would start)
    assert sup.tolerance_s == CFG.heartbeat_timeout_max_s
    assert sup.supervise(t + CFG.heartbeat_timeout_max_s * 1.01) is SafetyMode.HOLD


def test_a_stalled_event_loop_is_not_the_operators_silence_for_long():
    sup = Supervisor(CFG)
    sup.operator_seen(0.0)
    t = beats(sup, 0.0, [0.1] * 20)
    sup.listening(t)  # then the loop stalls: the beats wait unread in the socket
    assert sup.supervise(t + 0.9 * CFG.listen_stall_max_s) is SafetyMode.ATTENDED
    stalled = t + CFG.listen_stall_max_s + CFG.heartbeat_timeout_s * 1.1
    assert sup.supervise(stalled) is SafetyMode.HOLD  # a stall past its grace counts again


# ----- consent ---------------------------------------------------------------------------------

def test_contact_needs_an_ask_and_an_estop_or_release_withdraws_it():
    sup = Supervisor(CFG)
    sup.operator_seen(0.0)
    assert not sup.contact_allowed
    sup.allow_contact("a new touch")
    assert sup.contact_allowed and sup.consent_cause == "a new touch"
    sup.estop("test")
    assert not sup.contact_allowed
    sup.allow_contact("a new touch")  # refused under the e-stop
    assert not sup.contact_allowed
    sup.rearm()
    assert not sup.contact_allowed  # a re-arm is not an ask


def test_after_an_estop_and_a_rearm_the_robot_does_not_press_by_itself(runtime):
    """Attended throughout; in contact; e-stop, re-arm, then 4 s with no touch: no force, off the
    surface (simulator ground truth); then a new ask presses again."""
    dt = runtime.dt_s
    runtime.supervisor.operator_seen(time.monotonic() + 3600.0)
    runtime.supervisor.allow_contact("a new touch")
    steps = 0
    while not runtime.regulating:
        runtime.step(SNAPSHOT_EVERY_STEPS)
        steps += SNAPSHOT_EVERY_STEPS
        assert steps * dt < 10.0, "never reached contact"
    runtime.step(int(0.5 / dt))
    assert runtime.robot.true_contact_force_n() > 3.0
    runtime.supervisor.estop("test")
    runtime.step(int(1.0 / dt))
    runtime.supervisor.rearm()
    forces = []
    for _ in range(int(4.0 / dt / SNAPSHOT_EVERY_STEPS)):
        runtime.step(SNAPSHOT_EVERY_STEPS)
        forces.append(runtime.robot.true_contact_force_n())
    st = runtime.state()
    assert max(forces) == 0.0 and st["mode"] == "free" and st["safety"] == "attended" and not st["consent"]
    runtime.supervisor.allow_contact("Resume contact")
    runtime.step(int(3.0 / dt))
    assert runtime.robot.true_contact_force_n() > 0.5
