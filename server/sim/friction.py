"""Coulomb friction between the swab tip and the work surface, applied as body forces.

MuJoCo's soft friction cone (elliptic or pyramidal alike) cannot carry a sliding contact on
a stiff surface: in the sliding zone its normal force is D (mu T - N), where T is the slip
residual, about b v_slip with b = 2 / (d_max * timeconst) ~ 1000 /s here. So the solver asks
for a separating normal acceleration of about mu b v_slip (16 m/s^2 at 50 mm/s, mu 0.3) and
kicks the bodies apart every step. Measured with no controller at all (a 2 kg sphere pressed
with a constant 5 N onto the 1 kg, 2 kN/m plate, driven at 50 mm/s): the normal force
chatters 0..25 N, zero 80 % of the time, for both cones, any impratio, noslip, margin; 5.0 N
flat with mu = 0. So the contact in the scene is frictionless (condim 1) and the friction is
this explicit law:

    f_t = -min(mu N tanh(|v_t| / v_s), m_t |v_t| / dt) v_t / |v_t|

on the tip at the contact point (and the reaction on the surface), with N the contact's
normal force, v_t the tangential slip velocity of the tip relative to the surface and m_t
the apparent mass of that slip. The second bound stops the slip at most within one step, so
the explicit force cannot overshoot into a reversal however small v_s is. The forces go in
``xfrc_applied``, so the wrist force/torque sensor sees them as it would real friction.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


class TipFriction:
    """Computes the friction force from the last solved contact and applies it for the next step."""

    def __init__(self, model: mujoco.MjModel, tip_geom: int, surface_geom: int, mu: float,
                 slip_speed_m_s: float) -> None:
        if mu < 0.0 or slip_speed_m_s <= 0.0:
            raise ValueError("friction needs mu >= 0 and a positive slip speed")
        self.model = model
        self.mu = mu
        self.slip_speed_m_s = slip_speed_m_s
        self._geoms = {tip_geom, surface_geom}
        self._tip_geom = tip_geom
        self._bodies = (int(model.geom_bodyid[tip_geom]), int(model.geom_bodyid[surface_geom]))
        self.force_w = np.zeros(3)  # friction force on the tip now applied (world, N)
        self._f6 = np.zeros(6)
        self._jac = [np.zeros((3, model.nv)) for _ in range(2)]
        self._mobility = np.zeros((1, model.nv))

    def apply(self, data: mujoco.MjData) -> None:
        """Set the friction wrench on the tip and the surface for the coming step."""
        tip, surface = self._bodies
        data.xfrc_applied[tip] = 0.0
        data.xfrc_applied[surface] = 0.0
        self.force_w[:] = 0.0
        if self.mu == 0.0:
            return
        for i in range(data.ncon):
            c = data.contact[i]
            if {c.geom1, c.geom2} == self._geoms:
                self._add_contact(data, c, i)
        if np.any(self.force_w):
            data.xfrc_applied[tip, :3] = self.force_w
            data.xfrc_applied[surface, :3] = -self.force_w

    def _add_contact(self, data: mujoco.MjData, contact, index: int) -> None:
        m = self.model
        mujoco.mj_contactForce(m, data, index, self._f6)
        normal_n = self._f6[0]
        if normal_n <= 0.0:
            return
        point = contact.pos
        jac_tip, jac_surface = self._jac
        mujoco.mj_jac(m, data, jac_tip, None, point, self._bodies[0])
        mujoco.mj_jac(m, data, jac_surface, None, point, self._bodies[1])
        jac_rel = jac_tip - jac_surface
        v = jac_rel @ data.qvel
        n = contact.frame[:3]
        v_t = v - float(v @ n) * n
        speed = float(np.linalg.norm(v_t))
        if speed <= 0.0:
            return
        t_hat = v_t / speed
        j_t = (t_hat @ jac_rel)[None, :]
        mujoco.mj_solveM(m, data, self._mobility, j_t)
        mobility = float(self._mobility[0] @ j_t[0])  # 1 / apparent mass of the slip (1/kg)
        coulomb = self.mu * normal_n * math.tanh(speed / self.slip_speed_m_s)
        stop = speed / (mobility * m.opt.timestep) if mobility > 0.0 else coulomb
        force = -min(coulomb, stop) * t_hat
        self.force_w += force
        tip, surface = self._bodies
        # torques about each body's centre of mass (xfrc_applied convention)
        data.xfrc_applied[tip, 3:] += np.cross(point - data.xipos[tip], force)
        data.xfrc_applied[surface, 3:] += np.cross(point - data.xipos[surface], -force)
