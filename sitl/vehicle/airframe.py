"""The airframe: the paper's attitude model plus simple but real translational dynamics.

Attitude: solo_ilc.control.plant.AttitudePlant, eqs. (46)-(52), with the simulated (true)
inertia, its gyroscopic torque and the disturbance input. Translation: collective thrust
along the body -z axis (ZYX Euler, as ArduPilot), gravity, linear drag on the airspeed
(the velocity relative to the wind), in a north-east-down frame about the EKF origin. The
ground holds the vehicle level and still until the thrust lifts it.
"""

from __future__ import annotations

import math

from solo_ilc.control.plant import AttitudePlant

Vec3 = tuple[float, float, float]


class Airframe:
    def __init__(
        self, *, mass: float, gravity: float, inertia: Vec3, drag: float, dt: float, yaw: float
    ) -> None:
        self.mass = mass
        self.gravity = gravity
        self.inertia = inertia
        self.drag = drag
        self.plant = AttitudePlant(inertia, dt)
        self.x1: Vec3 = (0.0, 0.0, yaw)
        self.x2: Vec3 = (0.0, 0.0, 0.0)
        self.pos = [0.0, 0.0, 0.0]  # north, east, down, m
        self.vel = [0.0, 0.0, 0.0]  # m/s
        self.on_ground = True
        self.thrust = 0.0  # collective, N, as applied in the last step
        self.torque: Vec3 = (0.0, 0.0, 0.0)

    @property
    def dt(self) -> float:
        return self.plant.dt

    def set_dt(self, dt: float) -> None:
        self.plant = AttitudePlant(self.inertia, dt)

    @property
    def altitude(self) -> float:
        """Height above the origin (the ground), m."""
        return -self.pos[2]

    def step(
        self, torque: Vec3, disturbance: Vec3, thrust: float, wind: Vec3 = (0.0, 0.0, 0.0)
    ) -> None:
        self.torque = torque
        self.thrust = thrust
        dt = self.plant.dt
        phi, theta, psi = self.x1
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        # body z axis in NED (third column of Rz(psi) Ry(theta) Rx(phi)); thrust is along -z
        zn = cpsi * sth * cphi + spsi * sphi
        ze = spsi * sth * cphi - cpsi * sphi
        zd = cth * cphi
        if self.on_ground:
            if thrust * zd <= self.mass * self.gravity:
                return
            self.on_ground = False
        a = thrust / self.mass
        v, p, k = self.vel, self.pos, self.drag
        an = -a * zn - k * (v[0] - wind[0])
        ae = -a * ze - k * (v[1] - wind[1])
        ad = self.gravity - a * zd - k * (v[2] - wind[2])
        self.x1, self.x2 = self.plant.step(self.x1, self.x2, torque, disturbance)
        # semi-implicit Euler: velocity first, position with the new velocity
        v[0] += an * dt
        v[1] += ae * dt
        v[2] += ad * dt
        p[0] += v[0] * dt
        p[1] += v[1] * dt
        p[2] += v[2] * dt
        if p[2] >= 0.0 and v[2] >= 0.0:
            self.touch_down()

    def touch_down(self) -> None:
        """The ground: level, still, at height zero; yaw kept."""
        self.pos[2] = 0.0
        self.vel[0] = self.vel[1] = self.vel[2] = 0.0
        self.x1 = (0.0, 0.0, self.x1[2])
        self.x2 = (0.0, 0.0, 0.0)
        self.on_ground = True
