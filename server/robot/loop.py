"""One control period on any backend: read, control, command; the faults and the way back.

``RobotLoop.tick`` is what the 1 kHz loop runs, whatever the arm: read the state, run the
controller (or, first, the move home), write the torque, advance the simulator. The
runtime gives it the reference and the safety mode's engage/disengage; everything the arm
itself decides comes back as a fault:

* the arm stopped itself (a reflex, a communication violation, the user stop): no command is
  sent until the operator re-arms; ``rearm`` runs the arm's error recovery (refused, with the
  robot's reason, while the user stop is pressed), then the move home and a fresh controller
  (tared again in free space);
* the sensor failed (stale, saturated): the arm runs on with the last good reading, the
  controller disengages (the force ramps off and the tool lifts at ``lift_speed_m_s``), the
  reference holds; re-arming restarts from home the same way.

On the simulated arm nothing of this shows: it starts at home, so the controller starts at
once, exactly as before, and it never faults.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from ..config import Config
from ..control.controller import Controller, ControlOutput, gain_schedule
from ..control.model import ArmModel
from .homing import HomingMove
from .interface import Robot, RobotFault, RobotState

log = logging.getLogger("touchteleop.robot")


class RobotLoop:
    def __init__(self, cfg: Config, robot: Robot, arm: ArmModel, q_home_rad: np.ndarray) -> None:
        self.cfg = cfg
        self.robot = robot
        self.arm = arm
        self.q_home = np.asarray(q_home_rad, dtype=float)
        self.gains = gain_schedule(cfg, arm, self.q_home)  # solved now: force control starts inside a period
        self.controller: Controller | None = None
        self.homing: HomingMove | None = None
        self.fault: RobotFault | None = None
        self.last_state: RobotState | None = None
        self.last_tau = np.zeros(robot.n_joints)
        self._t_control0_s = 0.0
        self._engaged = False
        self._rearm_requested = False
        if not robot.adds_gravity:
            self.last_tau = arm.compute(self.q_home, np.zeros(robot.n_joints)).gravity_nm

    # ----- commands from the runtime ------------------------------------------------------
    def engage(self) -> None:
        self._engaged = True
        if self.controller is not None and self.fault is None:
            self.controller.engage()

    def disengage(self, t_s: float) -> None:
        self._engaged = False
        if self.controller is not None:
            self.controller.disengage(t_s - self._t_control0_s)

    def rearm(self) -> None:
        """Ask for the way back from a fault (done in the loop's own thread at its next period)."""
        self._rearm_requested = self.fault is not None

    @property
    def ready(self) -> bool:
        """Force control runs (not homing, no fault)."""
        return self.controller is not None and self.fault is None

    # ----- the period ---------------------------------------------------------------------
    def tick(self, ref_xy_m: np.ndarray) -> tuple[RobotState | None, ControlOutput | None]:
        """One period: (the state read, the controller's output); (None, None) while the arm is stopped."""
        if self._rearm_requested:
            self._recover()
        if self.fault is not None and self.fault.robot_stopped:
            return None, None
        try:
            state = self.robot.read()
        except RobotFault as fault:
            self._on_fault(fault, None)
            return None, None
        self.last_state = state
        if state.sensor_fault is not None and self.fault is None:
            self._on_fault(state.sensor_fault, state.t_s)
        out = None
        try:
            tau = self._home(state) if self.controller is None else None
            if tau is None:
                out = self.controller.step(dataclasses.replace(state, t_s=state.t_s - self._t_control0_s), ref_xy_m)
                tau = out.tau_nm
            self.robot.command(tau)
        except RobotFault as fault:
            self._on_fault(fault, state.t_s)
            return state, out
        self.last_tau = tau
        self.robot.advance()
        return state, out

    # ----- pieces -------------------------------------------------------------------------
    def _home(self, state: RobotState) -> np.ndarray | None:
        """The move home's torque; None once force control has started (at once if the arm is home)."""
        if self.homing is None:
            if float(np.abs(state.q_rad - self.q_home).max()) <= self.cfg.robot.home_tolerance_rad \
                    and self.fault is None:
                self._start_control(state)  # already home (the simulator starts there)
                return None
            log.info("moving to the home posture from %s", np.round(state.q_rad, 3).tolist())
            self.homing = HomingMove(self.cfg, self.arm, self.robot.limits, state.q_rad, self.q_home, state.t_s,
                                     self.last_tau)
        tau = self.homing.step(state)
        if self.homing.done and self.fault is None:
            log.info("home reached after %.1f s: force control starts", state.t_s - self.homing.t0_s)
            self.homing = None
            self._start_control(state, tau)
        return tau

    def _start_control(self, state: RobotState, tau0_nm: np.ndarray | None = None) -> None:
        self.controller = Controller(self.cfg, self.arm, state.q_rad, self.robot.limits, tau0_nm, self.gains)
        self._t_control0_s = state.t_s
        if not self._engaged:
            self.controller.disengage(0.0)

    def _on_fault(self, fault: RobotFault, t_s: float | None) -> None:
        log.error("fault (%s): %s", fault.kind.value, fault.message)
        self.fault = fault
        if self.controller is not None and t_s is not None:
            self.controller.disengage(t_s - self._t_control0_s)  # force off, tool up, while the arm runs

    def _recover(self) -> None:
        self._rearm_requested = False
        fault = self.fault
        if fault is None:
            return
        if fault.robot_stopped:
            try:
                self.robot.recover()
            except RobotFault as again:
                log.error("recovery refused: %s", again.message)
                self.fault = again
                return
            self.last_tau = np.zeros(self.robot.n_joints) if self.robot.adds_gravity else self.last_tau
        log.info("recovered from %s: moving home, then force control restarts", fault.kind.value)
        self.fault = None
        self.controller = None
        self.homing = None
