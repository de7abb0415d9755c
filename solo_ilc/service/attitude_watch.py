"""During a pass, the measured attitude against the reference: a pass whose error on any
axis stays beyond ``safety.max_attitude_error_deg`` for ``safety.max_attitude_error_s``
ends at once ("strayed").

Found on ArduPilot's own SITL: with c 20, mu 10 over a yaw loop the margin check judged
from the vehicle's parameters (yaw was not identifiable), the first pass spun the
aircraft (yaw error 180 deg, roll 17.8) and flew on to its last sample, every target
finite and within ANGLE_MAX. The margin check is only as good as its model; this is the
guard for when the model is wrong. The persistence keeps an ideal step in the reference
(the error is the step until the loop follows) from ending a pass.
"""

from __future__ import annotations

import math

from solo_ilc.control.angles import wrap_pi

Vec3 = tuple[float, float, float]
_AXES = ("roll", "pitch", "yaw")


class AttitudeWatch:
    """``check(k, e1)`` for each sample of a pass (e1 in rad); the reason to end it, or None."""

    def __init__(self, limit_deg: Vec3, persist_s: float, dt: float) -> None:
        self.limit = tuple(math.radians(d) for d in limit_deg)
        self.persist = max(1, math.ceil(persist_s / dt - 1e-9))
        self.dt = dt
        self._since: list[int | None] = [None, None, None]

    def check(self, k: int, e1: Vec3) -> str | None:
        for i in range(3):
            err = abs(wrap_pi(e1[i]))
            if err <= self.limit[i]:  # a NaN error is not within the limit either
                self._since[i] = None
                continue
            start = self._since[i]
            if start is None:
                start = self._since[i] = k
            if k - start + 1 >= self.persist:
                return (
                    f"{_AXES[i]} attitude error {math.degrees(err):.3g} deg beyond "
                    f"safety.max_attitude_error_deg {math.degrees(self.limit[i]):g} for "
                    f"{(k - start + 1) * self.dt:.2f} s (sample {k}): the outer loop is not "
                    "following the reference"
                )
        return None
