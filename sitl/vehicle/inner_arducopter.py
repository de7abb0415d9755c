"""The "arducopter" inner loop: ArduCopter 4's attitude controller structure, per axis.

What AC_AttitudeControl does with a target attitude (input_quaternion /
input_euler_angle_roll_pitch_yaw) and AC_PID does with the rate error, at the loop rate
(SCHED_LOOP_RATE, 400 Hz on a Solo), holding the latest target between updates:

1. input shaping (ATC_RATE_FF_ENAB): the shaped target moves towards the demand along a
   square-root profile with time constant ATC_INPUT_TC and acceleration ATC_ACCEL_x_MAX,
   plus the demand's own rate as feed-forward;
2. angle P (ATC_ANG_x_P) through the same square-root controller gives a rate target,
   limited to ATC_RATE_x_MAX;
3. rate PID (ATC_RAT_x_P/I/D/IMAX/FF with target, error and derivative filters FLTT,
   FLTE, FLTD) gives a normalised output in [-1, 1], which the motors turn into torque
   up to the airframe's limit (VehicleConfig.torque_limits).

Simplification: ArduPilot works on quaternion errors and body rates; this works per Euler
axis on the paper's model, whose rates are the Euler rates (eqs. (43)-(45)). The two agree
for the lean angles a Solo flies (ANGLE_MAX 20 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]
_PI = math.pi
_TWO_PI = 2.0 * math.pi
# AC_AttitudeControl's bounds on the angle controller's acceleration (half ATC_ACCEL_x_MAX).
_ACCEL_RP_CONTROLLER = (math.radians(40.0), math.radians(720.0))
_ACCEL_Y_CONTROLLER = (math.radians(10.0), math.radians(120.0))


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt: float) -> float:
    """ArduPilot's sqrt_controller (AP_Math/control.cpp): P near zero, sqrt far away."""
    if second_ord_lim <= 0.0:
        rate = error * p
    elif p == 0.0:
        rate = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        linear_dist = second_ord_lim / (p * p)
        if error > linear_dist:
            rate = math.sqrt(2.0 * second_ord_lim * (error - linear_dist / 2.0))
        elif error < -linear_dist:
            rate = -math.sqrt(2.0 * second_ord_lim * (-error - linear_dist / 2.0))
        else:
            rate = error * p
    if dt > 0.0:
        # do not overshoot the error in the last step
        lim = abs(error) / dt
        rate = max(-lim, min(lim, rate))
    return rate


def _linear_region(second_ord_lim: float, p: float, dt: float) -> float:
    """Half-width of the error band where sqrt_controller is exactly ``error * p``."""
    if p * dt >= 1.0 or p == 0.0:
        return 0.0
    return math.inf if second_ord_lim <= 0.0 else second_ord_lim / (p * p)


def lowpass_alpha(dt: float, cutoff_hz: float) -> float:
    """AC_PID's filter coefficient; a cutoff of 0 disables the filter."""
    if cutoff_hz <= 0.0:
        return 1.0
    return dt / (dt + 1.0 / (_TWO_PI * cutoff_hz))


@dataclass(frozen=True)
class ArduCopterGains:
    """Everything the loop reads, from the ATC_* parameters, in SI units."""

    ang_p: Vec3
    rat_p: Vec3
    rat_i: Vec3
    rat_d: Vec3
    imax: Vec3
    ff: Vec3
    fltt: Vec3  # Hz
    flte: Vec3
    fltd: Vec3
    accel_max: Vec3  # rad/s^2, 0 = unlimited
    rate_max: Vec3  # rad/s, 0 = unlimited
    input_tc: float  # s
    rate_ff_enabled: bool
    torque_limit: Vec3  # N m at a normalised output of 1


_STATE = ("target", "rate", "pid_target", "err", "deriv", "integ", "limited", "fresh")


class _Axis:
    """One axis of the controller: shaping, angle P, rate PID, with its constants resolved."""

    __slots__ = (
        "accel",
        "alpha_d",
        "alpha_e",
        "alpha_t",
        "ang_lin",
        "ang_p",
        "ctrl_accel",
        "deriv",
        "dt",
        "err",
        "ff",
        "fresh",
        "imax",
        "integ",
        "kd",
        "ki",
        "kp",
        "limited",
        "pid_target",
        "rate",
        "rate_max",
        "shape_lin",
        "shape_p",
        "shaping",
        "target",
    )

    def __init__(self, g: ArduCopterGains, i: int, dt: float) -> None:
        lo, hi = _ACCEL_Y_CONTROLLER if i == 2 else _ACCEL_RP_CONTROLLER
        a = g.accel_max[i]
        self.dt = dt
        self.accel = a
        self.ctrl_accel = 0.0 if a <= 0.0 else max(lo, min(hi, a / 2.0))
        self.ang_p = g.ang_p[i]
        self.shape_p = 1.0 / max(g.input_tc, 0.01)
        # where sqrt_controller is plain P (its last-step clamp is idle there while p dt < 1)
        self.ang_lin = _linear_region(self.ctrl_accel, self.ang_p, dt)
        self.shape_lin = _linear_region(a, self.shape_p, dt)
        self.shaping = g.rate_ff_enabled
        self.rate_max = g.rate_max[i]
        self.kp, self.ki, self.kd, self.ff, self.imax = (
            g.rat_p[i],
            g.rat_i[i],
            g.rat_d[i],
            g.ff[i],
            g.imax[i],
        )
        self.alpha_t = lowpass_alpha(dt, g.fltt[i])
        self.alpha_e = lowpass_alpha(dt, g.flte[i])
        self.alpha_d = lowpass_alpha(dt, g.fltd[i])
        self.target = 0.0  # shaped attitude target
        self.rate = 0.0  # its rate
        self.pid_target = self.err = self.deriv = self.integ = 0.0
        self.limited = False
        self.fresh = True

    def reset(self, angle: float) -> None:
        self.target = angle
        self.rate = 0.0
        self.integ = 0.0
        self.limited = False
        self.fresh = True

    def step(self, desired: float | None, desired_rate: float, y: float, gyro: float) -> float:
        """Normalised output for a demand (None: rate only), the angle y and the gyro."""
        dt = self.dt
        rmax = self.rate_max
        if desired is not None and not self.shaping:
            self.target, self.rate = desired, desired_rate
        else:
            rate = desired_rate
            if desired is not None:
                # input_shaping_angle: towards the demand along the sqrt profile
                e = (desired - self.target + _PI) % _TWO_PI - _PI
                if -self.shape_lin <= e <= self.shape_lin:
                    rate += e * self.shape_p
                else:
                    rate += sqrt_controller(e, self.shape_p, self.accel, dt)
                if rmax > 0.0:
                    rate = max(-rmax, min(rmax, rate))
            if self.accel > 0.0:
                step = self.accel * dt
                prev = self.rate
                if rate > prev + step:
                    rate = prev + step
                elif rate < prev - step:
                    rate = prev - step
            self.rate = rate
            self.target = (self.target + rate * dt + _PI) % _TWO_PI - _PI
        # angle P through the square-root controller, plus the shaped feed-forward
        e = (self.target - y + _PI) % _TWO_PI - _PI
        if -self.ang_lin <= e <= self.ang_lin:
            rate_target = e * self.ang_p + self.rate
        else:
            rate_target = sqrt_controller(e, self.ang_p, self.ctrl_accel, dt) + self.rate
        if rmax > 0.0:
            rate_target = max(-rmax, min(rmax, rate_target))
        # AC_PID::update_all, the motors' saturation limiting the integrator
        if self.fresh:
            self.fresh = False
            self.pid_target = rate_target
            self.err = rate_target - gyro
            self.deriv = 0.0
        else:
            last = self.err
            self.pid_target += self.alpha_t * (rate_target - self.pid_target)
            self.err += self.alpha_e * ((self.pid_target - gyro) - self.err)
            self.deriv += self.alpha_d * ((self.err - last) / dt - self.deriv)
        err = self.err
        if self.ki == 0.0:
            self.integ = 0.0
        elif not self.limited or (self.integ > 0.0) != (err > 0.0):
            integ = self.integ + err * self.ki * dt
            imax = self.imax
            self.integ = imax if integ > imax else (-imax if integ < -imax else integ)
        out = err * self.kp + self.integ + self.deriv * self.kd + self.pid_target * self.ff
        self.limited = out >= 1.0 or out <= -1.0
        return 1.0 if out > 1.0 else (-1.0 if out < -1.0 else out)


class ArduCopterInnerLoop:
    def __init__(self, gains: ArduCopterGains, dt: float) -> None:
        self.dt = dt
        self.gains = gains
        self.axes = (_Axis(gains, 0, dt), _Axis(gains, 1, dt), _Axis(gains, 2, dt))

    def set_gains(self, gains: ArduCopterGains) -> None:
        """New gains; the controller's state carries over."""
        self.gains = gains
        fresh = (_Axis(gains, 0, self.dt), _Axis(gains, 1, self.dt), _Axis(gains, 2, self.dt))
        for old, new in zip(self.axes, fresh, strict=True):
            for name in _STATE:
                setattr(new, name, getattr(old, name))
        self.axes = fresh

    def reset(self, y1: Vec3) -> None:
        """Relax: the target becomes the current attitude, integrators and filters clear."""
        for axis, angle in zip(self.axes, y1, strict=True):
            axis.reset(angle)

    @property
    def att_target(self) -> Vec3:
        r, p, y = self.axes
        return (r.target, p.target, y.target)

    @property
    def rate_ff(self) -> Vec3:
        r, p, y = self.axes
        return (r.rate, p.rate, y.rate)

    def update(
        self, desired: Vec3 | None, desired_rate: Vec3, y1: Vec3, y2: Vec3
    ) -> tuple[float, float, float]:
        """Torque for an attitude demand (None: rates only) with its rate feed-forward."""
        r, p, y = self.axes
        lim = self.gains.torque_limit
        if desired is None:
            return (
                r.step(None, desired_rate[0], y1[0], y2[0]) * lim[0],
                p.step(None, desired_rate[1], y1[1], y2[1]) * lim[1],
                y.step(None, desired_rate[2], y1[2], y2[2]) * lim[2],
            )
        return (
            r.step(desired[0], desired_rate[0], y1[0], y2[0]) * lim[0],
            p.step(desired[1], desired_rate[1], y1[1], y2[1]) * lim[1],
            y.step(desired[2], desired_rate[2], y1[2], y2[2]) * lim[2],
        )
