"""The 1 kHz loop in a process of its own, and the console's handle on it (``ArmProcess``).

pylibfranka holds the GIL while it waits in ``readOnce``; with any busy thread beside it the
worst period went from 20 ms to 90 ms (measured), and 20 late packets in a row stop a real arm.
So the loop gets a process to itself: the backend, the wrist sensor, the reference limiter,
the controller (``RobotLoop``), nothing else; on every backend, the embedded simulator too. It
talks to the console through shared memory (``mailbox``): the state out every
``STATE_EVERY_TICKS`` periods, in order, the target and the commands in. In the loop:

* garbage collection frozen (everything allocated at start-up moved out of the collector's
  sight, the collector off: the loop's per-period arrays are freed by reference counting);
* optional CPU affinity (``loop.cpus``) and real-time priority (``loop.rt_priority``, SCHED_FIFO
  where the user may; a refusal is logged, not fatal);
* libfranka's own real-time check (``robot.realtime``) on for real hardware;
* the console watched (``ConsoleLink``): silent past ``loop.command_timeout_s``, the loop stops
  pressing until it speaks again; gone, the loop stops.

Pacing: a real arm paces the loop itself (``read`` waits for its next state); the simulator
is paced here to the wall clock, catching up at most ``loop.max_catchup_steps`` at a time, and
its link counters (ticks, late ticks, the worst period: ``/metrics``) are those wall-clock
periods. Every period's wall-clock length goes into a ring (``periods``) that ``GET /api/loop``
and ``bench loop`` read.
"""

from __future__ import annotations

import dataclasses
import gc
import logging
import multiprocessing as mp
import os
import time

import numpy as np

from ..config import Config
from .interface import RobotFault
from .mailbox import COMMAND, FAULT_KINDS, MODES, PHASES, STATE, STATE_EVERY_TICKS, FaultText, Mailbox, StateRing

log = logging.getLogger("touchteleop.robot.loop")
PERIOD_RING = 1 << 16


def build_robot(cfg: Config, arm_model):
    """The configured backend (and its sensor); the simulator starts at home."""
    from ..control.controller import home_configuration
    from ..control.model import ArmModel

    q_home = home_configuration(cfg, ArmModel(cfg))
    kind = cfg.robot.kind
    if kind == "sim":
        from ..sim.robot import SimRobot

        return SimRobot(cfg, q_home), q_home
    from ..sensors.select import open_sensor

    if not cfg.robot.ip:
        raise ValueError(f"--robot {kind} needs --robot-ip (the arm's address, e.g. 172.16.0.2)")
    sensor = open_sensor(cfg, arm_model.sensor_pose)
    if kind == "fr3":
        from .fr3 import Fr3Robot

        return Fr3Robot(cfg, sensor), q_home
    from .panda import PandaRobot

    return PandaRobot(cfg, sensor), q_home


def _tune_process(cfg: Config) -> list[str]:
    """CPU affinity and real-time priority where allowed; returns what was refused."""
    notes = []
    lc = cfg.loop
    if lc.cpus:
        try:
            os.sched_setaffinity(0, set(lc.cpus))
        except (OSError, AttributeError) as exc:
            notes.append(f"CPU affinity {list(lc.cpus)} refused: {exc}")
    if lc.rt_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(lc.rt_priority))
        except (OSError, AttributeError) as exc:
            notes.append(f"real-time priority {lc.rt_priority} refused: {exc} (needs rtprio in limits.conf)")
    return notes


class LoopWriter:
    """Fills the state block from one period's state and output, in place, and appends it to the ring."""

    def __init__(self, ring: StateRing) -> None:
        self.ring = ring
        self.values = np.zeros(STATE.size)

    def publish(self, loop, state, out, stats, sim) -> None:
        """``sim``: the simulated arm, whose ground truth goes along (None on a real arm: NaN)."""
        v, s = self.values, STATE
        if state is not None:
            v[s["t"]] = state.t_s
            v[s["q"]] = state.q_rad
            v[s["dq"]] = state.dq_rad_s
        v[s["has_output"]] = out is not None
        if out is not None:
            v[s["tip"]] = out.tip_pos_m
            v[s["tip_rot"]] = out.tip_rot.reshape(-1)
            v[s["ref"]] = out.ref_pos_m
            v[s["force_n"]] = out.normal_force_n
            v[s["target_force_n"]] = out.target_force_n
            v[s["wrench"]] = out.wrench_tool if out.wrench_tool is not None else 0.0
            v[s["tau"]] = out.tau_nm
            v[s["mode"]] = MODES.index(out.mode)
            v[s["phase"]] = PHASES.index(out.phase)
            v[s["contact"]] = out.in_contact
            v[s["k_est"]] = out.k_est_n_per_m if out.k_est_n_per_m else np.nan
            g = out.gains
            v[s["gains"]] = dataclasses.astuple(g) if g is not None else np.nan
            v[s["axis"]] = out.pressing_axis if out.pressing_axis is not None else (0.0, 0.0, -1.0)
            v[s["tilt_deg"]] = out.tilt_deg
            v[s["curve_speed"]] = out.curve_speed_m_s if out.curve_speed_m_s is not None else np.nan
        if loop.controller is not None:
            v[s["hold_xy"]] = loop.controller.reference.position_xy_m
        v[s["ready"]] = loop.ready
        v[s["fault_kind"]] = FAULT_KINDS.index(loop.fault.kind) if loop.fault is not None else -1
        v[s["ticks"]] = stats.ticks
        v[s["late_ticks"]] = stats.late_ticks
        v[s["success_rate"]] = stats.success_rate
        v[s["worst_period_s"]] = stats.worst_period_s
        v[s["true_force_n"]] = sim.true_contact_force_n() if sim is not None else np.nan
        v[s["true_surface_depth_m"]] = sim.true_surface_displacement_m() if sim is not None else np.nan
        self.ring.write(v)


def loop_main(cfg_json: str, state_ring: StateRing, command_box: Mailbox, fault_text: FaultText, periods,
              conn) -> None:
    """The loop process: build, report ready (or the error), then run until told to stop (or orphaned)."""
    console_pid = os.getppid()
    cfg = Config.model_validate_json(cfg_json)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        from ..control.model import ArmModel
        from .loop import RobotLoop

        arm = ArmModel(cfg, robot_adds_gravity=cfg.robot.kind != "sim")
        robot, q_home = build_robot(cfg, arm)
        loop = RobotLoop(cfg, robot, arm, q_home)
        start_xy_m = arm.tip_pose(q_home).translation[:2]
    except (ValueError, RobotFault) as exc:  # a refusal with its reason: the console exits with it
        conn.send(("error", str(exc)))
        return
    except Exception as exc:  # noqa: BLE001 (anything else, named, to the console)
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    notes = _tune_process(cfg)
    conn.send(("ready", notes, q_home.tolist()))
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        _run(cfg, robot, loop, start_xy_m, state_ring, command_box, fault_text, periods, console_pid)
    finally:
        robot.close()


class ConsoleLink:
    """The loop's side of the command mailbox: the console's latest target and asks, and whether it still speaks.

    The console writes a command every snapshot period. If none comes for ``loop.command_timeout_s``
    (its process hung, or the thread that follows the loop died) the loop stops pressing: the
    force ramps off and the tool lifts, until commands come again. If the console's process is
    gone (killed without stopping the loop) the loop stops as if told to."""

    def __init__(self, box: Mailbox, timeout_s: float, start_xy_m: np.ndarray, console_pid: int) -> None:
        self.box, self.timeout_s, self.console_pid = box, timeout_s, console_pid
        self.target = start_xy_m.copy()  # the controller's own limiter takes it from the tool at bounded speed
        self.asked, self.rearms, self.stop, self.silent = False, 0.0, False, False
        self._seq = 0.0
        self._heard_s: float | None = None

    def poll(self, now_s: float) -> None:
        cmd = self.box.read()
        if cmd is not None:
            self.stop = bool(cmd[COMMAND["stop"]][0])
            self.target[:] = cmd[COMMAND["target"]]
            self.asked = bool(cmd[COMMAND["engaged"]][0])
            self.rearms = cmd[COMMAND["rearm_count"]][0]
            if cmd[0] != self._seq:
                self._seq, self._heard_s = cmd[0], now_s
        silent = self._heard_s is not None and now_s - self._heard_s > self.timeout_s
        if silent != self.silent:
            self.silent = silent
            if silent:
                log.warning("no command from the console for %.2f s: force off, tool lifted until it speaks again",
                            self.timeout_s)
            else:
                log.info("the console speaks again")

    @property
    def engaged(self) -> bool:
        """Pressing allowed: the console asks it and still speaks."""
        return self.asked and not self.silent

    def console_gone(self) -> bool:
        return os.getppid() != self.console_pid


def _run(cfg: Config, robot, loop, start_xy_m: np.ndarray, state_ring: StateRing, command_box: Mailbox,
         fault_text: FaultText, periods, console_pid: int) -> None:
    writer = LoopWriter(state_ring)
    dt = cfg.sim.timestep_s
    paced_here = cfg.robot.kind == "sim"
    ring = np.frombuffer(periods, dtype=np.float64)
    link = ConsoleLink(command_box, cfg.loop.command_timeout_s, start_xy_m, console_pid)
    engaged, rearms, n = False, 0.0, 0
    fault, faults = None, 0
    sim = robot if paced_here else None  # the simulated arm: its ground truth goes to the console
    t0 = last = time.perf_counter()
    while True:
        link.poll(last)
        if link.stop:
            return
        if link.rearms != rearms:
            rearms = link.rearms
            loop.rearm()
        if link.engaged != engaged:
            engaged = link.engaged
            state = loop.last_state
            loop.engage() if engaged else loop.disengage(state.t_s if state is not None else 0.0)
        if paced_here:
            due = t0 + (n + 1) * dt
            now = time.perf_counter()
            if due > now:
                time.sleep(due - now)
            elif now - due > cfg.loop.max_catchup_steps * dt:
                t0 += now - due  # fell too far behind: drop the wall time instead of spiralling
        publish = n % STATE_EVERY_TICKS == 0  # periods 0, 5, 10, ...: the state each one read
        state, out = loop.tick(link.target)
        if state is None:
            time.sleep(dt)  # the arm is stopped: wait for the re-arm without spinning
        now = time.perf_counter()
        ring[n % PERIOD_RING] = now - last
        if paced_here:
            _count_period(robot.stats, now - last, cfg.robot.late_tick_s)
        last = now
        n += 1
        if loop.fault is not fault:  # a new fault (or a new refusal): its text first, then its count
            fault = loop.fault
            if fault is not None:
                fault_text.write(fault.message)
                faults += 1
        if publish:
            writer.values[STATE["fault_count"]] = faults
            writer.values[STATE["loop_n"]] = n
            writer.values[STATE["wall_s"]] = now
            writer.publish(loop, state, out, robot.stats, sim)
            if link.console_gone():
                log.error("the console's process is gone: the control loop stops")
                return


def _count_period(stats, period_s: float, late_s: float) -> None:
    """The simulated arm's link health is its wall-clock period (a real arm's library counts its own)."""
    stats.ticks += 1
    stats.late_ticks += period_s > late_s
    stats.worst_period_s = max(stats.worst_period_s, period_s)


class ArmProcess:
    """The console's side: start the loop process, send it targets and commands, read its state."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg
        ctx = mp.get_context("spawn")
        self.state_ring = StateRing(STATE, ctx=ctx)
        self.command_box = Mailbox(COMMAND, ctx)
        self.fault_text = FaultText.create(ctx)
        self.periods = ctx.RawArray("d", PERIOD_RING)
        self._cmd = np.zeros(COMMAND.size)
        self._rearms = 0
        recv, send = ctx.Pipe(duplex=False)
        self.proc = ctx.Process(target=loop_main, name="control-loop", daemon=True,
                                args=(cfg.model_dump_json(), self.state_ring, self.command_box, self.fault_text,
                                      self.periods, send))
        self.proc.start()
        send.close()
        if not recv.poll(cfg.loop.start_timeout_s):
            self.stop()
            raise RuntimeError(f"the control loop did not start within {cfg.loop.start_timeout_s:g} s")
        try:
            kind, *rest = recv.recv()
        except EOFError:
            kind, rest = "error", ["the control loop process exited"]
        if kind == "error":
            self.proc.join(timeout=3)
            raise ValueError(rest[0])
        self.notes, self.q_home = rest[0], np.asarray(rest[1])
        for note in self.notes:
            log.warning("%s", note)

    def send(self, target_xy: np.ndarray, engaged: bool) -> None:
        c = self._cmd
        c[COMMAND["target"]] = target_xy
        c[COMMAND["engaged"]] = engaged
        c[COMMAND["rearm_count"]] = self._rearms
        self.command_box.write(c)

    def rearm(self) -> None:
        """The loop runs the arm's recovery (if it faulted) at its next period."""
        self._rearms += 1

    def read(self) -> np.ndarray | None:
        """The newest state block (None before the first)."""
        return self.state_ring.latest()

    def read_new(self) -> np.ndarray:
        """Every state block since the last call, oldest first (rows of a reused buffer)."""
        return self.state_ring.read_new()

    @property
    def dropped(self) -> int:
        """State blocks the console was too late for (the ring had moved on)."""
        return self.state_ring.dropped

    def timing(self, periods_done: int, window_s: float) -> dict:
        """Wall-clock period statistics over the last ``window_s`` (ms), from the loop's own ring."""
        n = min(periods_done, PERIOD_RING)
        ring = np.frombuffer(self.periods, dtype=np.float64)
        last = ring[np.arange(periods_done - n, periods_done) % PERIOD_RING]
        within = np.cumsum(last[::-1]) <= window_s  # the periods that ended in the last window_s
        ms = last[::-1][within] * 1e3
        seen = {"pid": self.proc.pid, "states_dropped": self.dropped, "periods": int(ms.size)}
        if ms.size < 2:
            return seen
        late_ms = self.cfg.robot.late_tick_s * 1e3
        return seen | {"p50_ms": round(float(np.percentile(ms, 50)), 3),
                "p99_ms": round(float(np.percentile(ms, 99)), 3), "max_ms": round(float(ms.max()), 3),
                "late": int((ms > late_ms).sum()), "late_ms": late_ms}

    def fault_message(self) -> str:
        return self.fault_text.read()

    def alive(self) -> bool:
        return self.proc.is_alive()

    def stop(self) -> None:
        self._cmd[COMMAND["stop"]] = 1.0
        self.command_box.write(self._cmd)
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=2)
