"""What the world does to the vehicle: disturbance torques, wind and sensor noise, seeded.

The pass clock starts at the ILC_PASS marker (docs/link.md). The step disturbance of
eq. (63) and the gusts (of torque and of wind) act in pass time only; a gust's realisation
depends on the seed and the pass index alone, so a pass repeats exactly from run to run
and differs from the pass before. The wind's steady part and its field over the ground
blow always. Noise comes from one stream per run, drawn once per loop tick, so lockstep
runs with the same seed measure the same values.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.scenario import GustConfig, NoiseConfig, StepDisturbance, WindConfig

Vec3 = tuple[float, float, float]
_BLOCK = 4096
_ZERO: Vec3 = (0.0, 0.0, 0.0)


class NormalStream:
    """Standard normal draws in blocks, so the per-tick cost is an index, not a call."""

    def __init__(self, seed: int, key: tuple[int, ...], width: int) -> None:
        self._rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, *key])))
        self._width = width
        self._rows: list[list[float]] = []
        self._i = 0

    def draw(self) -> list[float]:
        if self._i >= len(self._rows):
            self._rows = self._rng.standard_normal((_BLOCK, self._width)).tolist()
            self._i = 0
        row = self._rows[self._i]
        self._i += 1
        return row


def _per_axis_rad(deg: float | Vec3) -> Vec3:
    """One standard deviation for every axis, or one per axis, in radians."""
    d = (deg, deg, deg) if isinstance(deg, int | float) else deg
    return (math.radians(d[0]), math.radians(d[1]), math.radians(d[2]))


class SensorNoise:
    """Zero-mean Gaussian noise on what the vehicle measures (attitude, rates, position)."""

    def __init__(self, cfg: NoiseConfig, seed: int) -> None:
        self.att = _per_axis_rad(cfg.attitude_deg)
        self.rate = _per_axis_rad(cfg.rate_dps)
        self.pos = cfg.position_m
        self.vel = cfg.velocity_ms
        self.attitude_on = max(self.att) > 0.0 or max(self.rate) > 0.0
        self.position_on = self.pos > 0.0 or self.vel > 0.0
        self._att_stream = NormalStream(seed, (0x5E, 1), 6)
        self._pos_stream = NormalStream(seed, (0x5E, 2), 6)

    def attitude(self) -> list[float]:
        n = self._att_stream.draw()
        a, r = self.att, self.rate
        return [n[0] * a[0], n[1] * a[1], n[2] * a[2], n[3] * r[0], n[4] * r[1], n[5] * r[2]]

    def position(self) -> list[float]:
        n = self._pos_stream.draw()
        p, v = self.pos, self.vel
        return [n[0] * p, n[1] * p, n[2] * p, n[3] * v, n[4] * v, n[5] * v]


class Disturbance:
    """Torque on the airframe: the scenario's step (eq. (63)) plus gusts, in pass time."""

    def __init__(
        self, step: StepDisturbance | None, gusts: GustConfig | None, seed: int, dt: float
    ) -> None:
        self.step = step
        self.gusts = gusts
        self.seed = seed
        self.dt = dt
        self.pass_index: int | None = None
        self._t0_us = 0
        self._gust: list[float] = [0.0, 0.0, 0.0]
        self._gust_stream: NormalStream | None = None
        self._a = math.exp(-dt / gusts.tau) if gusts is not None else 0.0
        self._b = math.sqrt(1.0 - self._a * self._a)

    def begin_pass(self, index: int, t0_us: int) -> None:
        self.pass_index = index
        self._t0_us = t0_us
        self._gust = [0.0, 0.0, 0.0]
        if self.gusts is not None:
            self._gust_stream = NormalStream(self.seed, (0x6, max(index, 0)), 3)

    def end_pass(self) -> None:
        self.pass_index = None
        self._gust_stream = None

    def pass_time(self, now_us: int) -> float | None:
        if self.pass_index is None:
            return None
        return (now_us - self._t0_us) * 1e-6

    def torque(self, now_us: int) -> Vec3:
        """d(k) for the step starting at ``now_us``."""
        t = self.pass_time(now_us)
        if t is None:
            return _ZERO
        dx = dy = dz = 0.0
        step = self.step
        if step is not None and t >= step.start and (step.end is None or t < step.end):
            dx, dy, dz = step.torque
        stream = self._gust_stream
        if stream is not None and self.gusts is not None:
            n = stream.draw()
            g, a, b, std = self._gust, self._a, self._b, self.gusts.torque_std
            g[0] = a * g[0] + b * std[0] * n[0]
            g[1] = a * g[1] + b * std[1] * n[1]
            g[2] = a * g[2] + b * std[2] * n[2]
            dx, dy, dz = dx + g[0], dy + g[1], dz + g[2]
        return (dx, dy, dz)


class Wind:
    """The air's velocity (m/s NED) where the vehicle is: ``mean``, plus the field
    A (sin(2 pi e / L), cos(2 pi n / L)) over the ground, plus, during a pass, gusts: a
    first-order (Ornstein-Uhlenbeck) process per horizontal axis, seeded by the pass."""

    def __init__(self, cfg: WindConfig, seed: int, dt: float) -> None:
        self.cfg = cfg
        self.seed = seed
        self._k = 2.0 * math.pi / cfg.field_wavelength
        self._gust = [0.0, 0.0]
        self._stream: NormalStream | None = None
        self.set_dt(dt)

    def set_dt(self, dt: float) -> None:
        """The loop tick the gusts are drawn at (their statistics do not depend on it)."""
        self._a = math.exp(-dt / self.cfg.gust_tau)
        self._b = math.sqrt(1.0 - self._a * self._a) * self.cfg.gust_std

    def begin_pass(self, index: int) -> None:
        self._gust = [0.0, 0.0]
        if self.cfg.gust_std > 0.0:
            self._stream = NormalStream(self.seed, (0x71, max(index, 0)), 2)

    def end_pass(self) -> None:
        self._stream = None
        self._gust = [0.0, 0.0]

    def velocity(self, north: float, east: float) -> Vec3:
        """The wind for the step starting now, at ``north``, ``east`` (m from the origin)."""
        m, amp = self.cfg.mean, self.cfg.field_amplitude
        g = self._gust
        stream = self._stream
        if stream is not None:
            n = stream.draw()
            g[0] = self._a * g[0] + self._b * n[0]
            g[1] = self._a * g[1] + self._b * n[1]
        return (
            m[0] + amp * math.sin(self._k * east) + g[0],
            m[1] + amp * math.cos(self._k * north) + g[1],
            m[2],
        )
