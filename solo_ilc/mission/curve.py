"""A smooth path between two stops, parameterised by arc length.

Any smooth p(u) will do (``PathFunction``): the legs and rounded corners of plain waypoints
(``corners``) or, through spline waypoints, an interpolating B-spline of degree up to 5 on
chord length (``curve_through``): degree 5 makes the path C4, so acceleration (attitude),
jerk (attitude rate) and snap (angular acceleration) along it are continuous. Fewer points
get the highest degree they support (2 points: a line). The path is sampled densely once;
arc length s(u), its smooth inverse u(s), curvature and the unit tangent come from those
samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline, make_interp_spline

FloatArray = NDArray[np.float64]
SAMPLES_PER_M = 50
MIN_SAMPLES = 2001


class PathFunction(Protocol):
    """p(u) (len(u), 3) and its ``nu``-th derivative, as scipy's splines and polynomials."""

    def __call__(self, x: FloatArray, nu: int = 0) -> FloatArray: ...


@dataclass(frozen=True)
class Curve:
    """Dense samples of the curve at parameters ``u`` (leg i runs from ``u_knots[i]`` to
    ``u_knots[i + 1]``): arc length ``s``, position (M, 3) NED, unit tangent, curvature
    (1/m)."""

    spline: PathFunction
    u_of_s: BSpline
    u_knots: FloatArray
    u: FloatArray
    s: FloatArray
    position: FloatArray
    tangent: FloatArray
    curvature: FloatArray

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def at(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Position and unit tangent (each (len(s), 3)) at arc lengths ``s``."""
        u = self.u_of_s(np.clip(s, 0.0, self.length))
        d = self.spline(u, 1)
        return np.asarray(self.spline(u)), d / np.linalg.norm(d, axis=1, keepdims=True)


def curve_through(points: FloatArray) -> Curve:
    """The curve through ``points`` (m + 1, 3), m >= 1, no two consecutive ones equal."""
    chord = np.linalg.norm(np.diff(points, axis=0), axis=1)
    u_knots = np.concatenate(([0.0], np.cumsum(chord)))
    spline = make_interp_spline(u_knots, points, k=min(5, len(points) - 1))
    return sampled_curve(spline, u_knots)


def sampled_curve(path: PathFunction, u_knots: FloatArray) -> Curve:
    """The curve p(u), u in [0, ``u_knots[-1]``], sampled for the time law; p must be C3
    or smoother for the attitude rate to be continuous."""
    m = max(MIN_SAMPLES, int(u_knots[-1] * SAMPLES_PER_M) + 1)
    u = np.linspace(0.0, u_knots[-1], m)
    d1 = path(u, 1)
    d2 = path(u, 2)
    speed = np.linalg.norm(d1, axis=1)
    if np.min(speed) < 1e-6 * max(1.0, float(np.max(speed))):
        raise ValueError("the curve through these points has a cusp; spread the points out")
    # Arc length by the trapezoid rule on the dense samples.
    s = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(u))))
    curvature = np.linalg.norm(np.cross(d1, d2), axis=1) / speed**3
    # Quintic inverse: smooth enough that p(t) = c(u(s(t))) keeps the curve's C4.
    u_of_s = make_interp_spline(s, u, k=5)
    return Curve(
        spline=path,
        u_of_s=u_of_s,
        u_knots=u_knots,
        u=u,
        s=s,
        position=np.asarray(path(u)),
        tangent=d1 / speed[:, None],
        curvature=curvature,
    )
