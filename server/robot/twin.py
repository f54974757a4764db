"""The console's view of an arm whose loop runs in its own process: state, output, fault, a live twin.

``ArmTwin`` starts the loop process (``process.ArmProcess``) and turns each new state block into
what the runtime handles for an arm in its own process: a ``RobotState``, the controller's
``ControlOutput`` (None while the arm moves home or is stopped), where its limited reference is
(``hold_xy_m``: a held reference stops there) and the fault's text. For the view it keeps our
MuJoCo scene's joint layout: ``qpos`` puts the arm's measured joints into it, so the renderer
draws our model where the arm is (a live twin). The simulated arm also sends its ground truth:
the contact force and the surface's depth on its spring, so the view presses the surface in as
the simulator does; on a real arm the surface stays at rest.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from ..config import Config
from ..control.admittance import NormalGains
from ..control.controller import ControlOutput
from .interface import RobotState
from .mailbox import FAULT_KINDS, MODES, PHASES, STATE
from .process import ArmProcess


class ArmTwin:
    n_joints = 7

    def __init__(self, cfg: Config, scene, home_xy_m: np.ndarray) -> None:
        """``home_xy_m``: the tool's x-y at the home posture (a held reference's place before the first state)."""
        self.cfg = cfg
        self.scene = scene
        self.model = scene.model
        self.process = ArmProcess(cfg)
        self.q_home = self.process.q_home
        self._qpos = np.zeros(self.model.nq)
        self._qpos[scene.arm_qpos_adr] = self.q_home
        self._fault_count = 0.0
        self.fault: str | None = None
        self.fault_kind: str | None = None
        self.true_force_n: float | None = None
        self.hold_xy_m = np.array(home_xy_m, dtype=float)[:2]  # the loop's limited reference, from each output
        self.wall_s = 0.0  # the loop's wall clock (perf_counter) at the state taken last
        self.dead = False
        self._last_state: RobotState | None = None
        self.link = {"ticks": 0.0, "late_ticks": 0.0, "success_rate": 1.0, "worst_period_s": 0.0, "loop_n": 0.0}

    def poll(self) -> Iterator[tuple[RobotState, ControlOutput | None]]:
        """Every state the loop wrote since the last poll, oldest first; the twin (its view, its
        truth, the fault) moves to each as it is taken, so read it between one and the next."""
        got = False
        for v in self.process.read_new():
            got = True
            yield self._take(v)
        if not got:
            yield from self._if_dead()

    def _take(self, v: np.ndarray) -> tuple[RobotState, ControlOutput | None]:
        s = STATE
        q = v[s["q"]].copy()
        self._qpos[self.scene.arm_qpos_adr] = q
        self._fault_updates(v)
        tf = float(v[s["true_force_n"]][0])
        self.true_force_n = None if math.isnan(tf) else tf
        depth = float(v[s["true_surface_depth_m"]][0])
        if not math.isnan(depth):
            self._qpos[self.scene.surface_qpos_adr] = -depth
        for k in self.link:
            self.link[k] = float(v[s[k]][0])
        self.wall_s = float(v[s["wall_s"]][0])
        state = RobotState(float(v[s["t"]][0]), q, v[s["dq"]].copy(), v[s["wrench"]].copy())
        self._last_state = state
        if not v[s["has_output"]][0]:
            return state, None
        self.hold_xy_m[:] = v[s["hold_xy"]]
        return state, self._output(v)

    def _if_dead(self) -> Iterator[tuple[RobotState, None]]:
        """A loop process that died is a fault too (once: the state then stands still)."""
        if self.dead or self.process.alive() or self._last_state is None:
            return
        self.dead = True
        self.fault, self.fault_kind = (f"the control loop process exited (code {self.process.proc.exitcode}): "
                                       "restart the console"), "robot"
        yield self._last_state, None

    @property
    def dropped(self) -> int:
        """States the console was too late to take (it fell more than the ring behind)."""
        return self.process.dropped

    def _fault_updates(self, v: np.ndarray) -> None:
        if self.dead:
            return
        kind = int(v[STATE["fault_kind"]][0])
        count = v[STATE["fault_count"]][0]
        if kind < 0:
            self.fault = self.fault_kind = None
        elif count != self._fault_count or self.fault is None:
            self.fault, self.fault_kind = self.process.fault_message(), FAULT_KINDS[kind].value
        self._fault_count = count

    @staticmethod
    def _output(v: np.ndarray) -> ControlOutput:
        s = STATE
        gains = v[s["gains"]]
        k_est = float(v[s["k_est"]][0])
        curve = float(v[s["curve_speed"]][0])
        return ControlOutput(
            tau_nm=v[s["tau"]].copy(), tip_pos_m=v[s["tip"]].copy(), tip_rot=v[s["tip_rot"]].reshape(3, 3).copy(),
            ref_pos_m=v[s["ref"]].copy(), mode=MODES[int(v[s["mode"]][0])].value,
            phase=PHASES[int(v[s["phase"]][0])].value, normal_force_n=float(v[s["force_n"]][0]),
            target_force_n=float(v[s["target_force_n"]][0]), in_contact=bool(v[s["contact"]][0]),
            pressing_axis=v[s["axis"]].copy(), wrench_tool=v[s["wrench"]].copy(), tilt_deg=float(v[s["tilt_deg"]][0]),
            k_est_n_per_m=None if math.isnan(k_est) else k_est,
            gains=None if math.isnan(gains[0]) else NormalGains(*map(float, gains)),
            curve_speed_m_s=None if math.isnan(curve) else curve,
        )

    def timing(self, window_s: float) -> dict:
        """The loop's period statistics over the last ``window_s``."""
        return self.process.timing(int(self.link["loop_n"]), window_s)

    def send(self, target_xy: np.ndarray, engaged: bool) -> None:
        self.process.send(target_xy, engaged)

    def rearm(self) -> None:
        self.process.rearm()

    @property
    def nq(self) -> int:
        """Position coordinates of our scene (the arm's joints, the surface's slide)."""
        return self.model.nq

    def copy_qpos(self, out: np.ndarray) -> None:
        """Our scene's positions with the arm's measured joints (the renderer's live twin)."""
        out[:] = self._qpos

    def qpos(self) -> np.ndarray:
        return self._qpos.copy()

    def true_contact_force_n(self) -> float | None:
        """The stand-in's or simulator's truth where the loop has one; None on a real arm."""
        return self.true_force_n

    def close(self) -> None:
        self.process.stop()
