"""The state snapshot: the robot at one instant, as the API, the frames, the recorder and the inspector see it.

The control loop publishes one every ``SNAPSHOT_EVERY_STEPS`` ticks (200 Hz). A snapshot is a
structure with fixed fields; the runtime allocates a ring of them at start and fills the next
one in place (``fill``), so the hot path builds no dict and encodes no JSON. Readers off the hot
path take a ``copy`` or the wire form (``to_wire``): the JSON object of ``GET /api/state`` and of
every frame header, rounded for the wire, built at the rate someone asks for it.
"""

from __future__ import annotations

import threading

import numpy as np

from ..control.admittance import NormalGains
from ..control.controller import ControlOutput
from ..robot.interface import RobotState

UP = (0.0, 0.0, 1.0)


def _rounded(values: np.ndarray, digits: int) -> list[float]:
    return [round(float(x), digits) for x in values]


class StateSnapshot:
    """One instant of the robot: sim time, tool, reference, force, modes, input, trial summary."""

    __slots__ = ("id", "t_s", "ee_m", "ref_m", "target_xy_m", "normal_force_n", "sim_contact_force_n",
                 "wrench", "mode", "phase", "target_force_n", "contact", "k_est_n_per_m", "gains", "normal",
                 "tilt_deg", "curve_speed_m_s", "safety", "safety_cause", "safety_for_s", "consent", "consent_cause",
                 "operator", "seq", "rtf", "tau_nm", "has_tau", "trial", "q_rad", "dq_rad_s", "tip_rot", "has_rot",
                 "fault")

    def __init__(self, n_joints: int) -> None:
        self.id = 0
        self.t_s = 0.0
        self.ee_m = np.zeros(3)  # tool tip, world
        self.ref_m = np.zeros(3)  # the controller's reference point, world
        self.target_xy_m = np.zeros(2)  # the last accepted input point, world x-y
        self.normal_force_n = 0.0  # the controller's tared, filtered reading, positive pressing
        self.sim_contact_force_n: float | None = 0.0  # simulator (or stand-in) ground truth; None on a real arm
        self.wrench = np.zeros(6)  # contact wrench, tool (sensor) frame, N and N m
        self.mode = "free"
        self.phase = "none"
        self.target_force_n = 0.0
        self.contact = False
        self.k_est_n_per_m: float | None = None
        self.gains: NormalGains | None = None
        self.normal = np.array(UP)  # estimated outward surface normal, world
        self.tilt_deg = 0.0
        self.curve_speed_m_s: float | None = None  # the curve governor holds the reference to this speed
        self.safety = "released"
        self.safety_cause = ""  # why the safety mode is what it is (the supervisor's episode)
        self.safety_for_s = 0.0  # wall time since it became so
        self.consent = False  # the operator has asked to press since it was last withdrawn
        self.consent_cause = ""  # the act that allowed it, or what withdrew it
        self.operator = False  # a finger holds a stroke
        self.seq = 0  # the last input applied
        self.rtf = 1.0
        self.tau_nm = np.zeros(n_joints)
        self.has_tau = False
        self.trial: dict | None = None  # the trial slot's small summary (replaced whole, never mutated)
        self.q_rad = np.zeros(n_joints)
        self.dq_rad_s = np.zeros(n_joints)
        self.tip_rot = np.eye(3)
        self.has_rot = False
        self.fault: str | None = None  # the arm's or its sensor's fault, in the robot's words

    def fill(self, sid: int, robot: RobotState, tip_pos_m: np.ndarray, ref_pos_m: np.ndarray,
             out: ControlOutput | None) -> None:
        """The robot's and the controller's part, in place (``out`` None: before the first control step)."""
        self.id, self.t_s = sid, robot.t_s
        self.q_rad[:] = robot.q_rad
        self.dq_rad_s[:] = robot.dq_rad_s
        self.ee_m[:] = tip_pos_m
        self.ref_m[:] = ref_pos_m
        if out is None:
            self.wrench[:] = 0.0
            self.normal_force_n = 0.0
            self.mode, self.phase, self.target_force_n, self.contact = "free", "none", 0.0, False
            self.k_est_n_per_m, self.gains, self.tilt_deg, self.curve_speed_m_s = None, None, 0.0, None
            self.normal[:] = UP
            self.has_tau = self.has_rot = False
            return
        if out.wrench_tool is not None:  # None before the controller's first step (it is untared then)
            self.wrench[:] = out.wrench_tool
            self.normal_force_n = out.normal_force_n
        else:
            self.wrench[:] = 0.0
            self.normal_force_n = 0.0
        self.mode, self.phase = out.mode, out.phase
        self.target_force_n, self.contact = out.target_force_n, bool(out.in_contact)
        self.k_est_n_per_m, self.gains, self.tilt_deg = out.k_est_n_per_m, out.gains, out.tilt_deg
        self.curve_speed_m_s = out.curve_speed_m_s
        if out.pressing_axis is not None:
            np.negative(out.pressing_axis, out=self.normal)
        else:
            self.normal[:] = UP
        self.tau_nm[:] = out.tau_nm
        self.tip_rot[:] = out.tip_rot
        self.has_tau = self.has_rot = True

    def copy(self) -> StateSnapshot:
        """An independent copy, for a reader that keeps it past the ring's turn (the recorder)."""
        twin = StateSnapshot(len(self.q_rad))
        twin.copy_from(self)
        return twin

    def copy_from(self, other: StateSnapshot) -> None:
        for name in self.__slots__:
            value = getattr(other, name)
            if isinstance(value, np.ndarray):
                getattr(self, name)[...] = value
            else:
                setattr(self, name, value)

    def to_wire(self) -> dict:
        """The JSON object ``GET /api/state`` and each frame header carry (docs/protocol.md)."""
        g = self.gains
        return {
            "t": round(self.t_s, 4),
            "ee": _rounded(self.ee_m, 5),
            "ref": _rounded(self.ref_m, 5),
            "target": _rounded(self.target_xy_m, 5),
            "normal_force": round(float(self.normal_force_n), 3),
            "sim_contact_force": round(self.sim_contact_force_n, 3) if self.sim_contact_force_n is not None else None,
            "wrench": _rounded(self.wrench, 3),
            "mode": self.mode,
            "fault": self.fault,
            "phase": self.phase,
            "target_force": round(self.target_force_n, 3),
            "contact": self.contact,
            "k_est": round(self.k_est_n_per_m, 1) if self.k_est_n_per_m else None,
            "gains": {"kp": round(g.kp_n_per_m, 1), "kd": round(g.kd_ns_per_m, 2), "ba": round(g.ba_ns_per_m, 2),
                      "ma": round(g.ma_kg, 4)} if g is not None else None,
            "normal": _rounded(self.normal, 4),
            "tilt_deg": round(self.tilt_deg, 2),
            "curve_speed": round(self.curve_speed_m_s, 4) if self.curve_speed_m_s is not None else None,
            "safety": self.safety,
            "safety_cause": self.safety_cause,
            "safety_for_s": round(self.safety_for_s, 2),
            "consent": self.consent,
            "consent_cause": self.consent_cause,
            "operator": self.operator,
            "seq": self.seq,
            "rtf": round(self.rtf, 3),
            "tau": _rounded(self.tau_nm, 2) if self.has_tau else None,
            "trial": self.trial,
        }


class SnapshotRing:
    """The last ``size`` snapshots, allocated once; the newest is filled in place under the lock.

    A rendered frame names the snapshot it shows by id; ``find`` hands it back while it is still
    in the ring (``size`` snapshots at 200 Hz: over a second)."""

    def __init__(self, size: int, n_joints: int) -> None:
        self.lock = threading.Lock()
        self._slots = [StateSnapshot(n_joints) for _ in range(size)]
        self._latest = self._slots[0]
        self._next_id = 1

    def next(self) -> StateSnapshot:
        """The slot to fill next (the caller holds ``lock``, fills it and then calls ``publish``)."""
        return self._slots[self._next_id % len(self._slots)]

    @property
    def next_id(self) -> int:
        return self._next_id

    def publish(self, snap: StateSnapshot) -> None:
        self._latest = snap
        self._next_id += 1

    @property
    def latest(self) -> StateSnapshot:
        """The newest snapshot (read it under ``lock``, or copy it)."""
        return self._latest

    def find(self, sid: int) -> StateSnapshot | None:
        """The snapshot ``sid`` if it is still in the ring (read it under ``lock``)."""
        snap = self._slots[sid % len(self._slots)]
        return snap if snap.id == sid else None


class RealTimeFactor:
    """Simulated over wall time across the last ``window`` snapshots, in preallocated arrays."""

    def __init__(self, window: int) -> None:
        self._wall = np.zeros(window)
        self._sim = np.zeros(window)
        self._n = 0

    def add(self, wall_s: float, sim_s: float) -> float:
        size = len(self._wall)
        k = self._n % size
        self._wall[k], self._sim[k] = wall_s, sim_s
        self._n += 1
        first = 0 if self._n <= size else self._n % size
        w0, s0 = self._wall[first], self._sim[first]
        return (sim_s - s0) / (wall_s - w0) if wall_s > w0 else 1.0
