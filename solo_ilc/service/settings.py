"""The service's sections of ``config/solo.yaml``: ``safety``, ``preflight``, ``fly`` and
``arducopter``.

``SoloConfig`` (``solo_ilc.config``) carries them next to ``link`` (``LinkConfig``), so one
file holds everything and a mistyped key is refused at load with the file and the key.
Every duration is in vehicle seconds: the link measures them on the vehicle's clock, so
the simulator's lockstep and speed-up scale them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from solo_ilc.configio import spec
from solo_ilc.control.ilsmc import Rates
from solo_ilc.control.learning import QEdges
from solo_ilc.link.copter_modes import mode_number

Vec3 = tuple[float, float, float]
LearnAxes = Literal["all", "moving", "filtered"]
LearningGain = Literal["fixed", "noise-adaptive"]


@dataclass(frozen=True)
class SafetyConfig:
    """What ends a pass, and what the service does then."""

    lean_limit_deg: float | None = field(
        default=None,
        metadata=spec(gt=0, lt=90, doc="deg per axis; may only tighten ANGLE_MAX (None: it)"),
    )
    link_loss_s: float = field(
        default=0.3,
        metadata=spec(gt=0, le=5, doc="no ATTITUDE this long during a pass: the pass ends"),
    )
    link_recovery_s: float = field(
        default=10.0,
        metadata=spec(gt=0, doc="after a link loss, how long to wait for the vehicle again"),
    )
    safe_mode: str = field(
        default="LOITER",
        metadata=spec(doc="mode the service commands when it ends a pass itself"),
    )
    max_path_error_m: float = field(
        default=20.0,
        metadata=spec(
            gt=0,
            doc="m: a waypoint pass that strays this far (horizontally) from its planned "
            "position ends at once; the shipped missions' unlearned first pass stays within",
        ),
    )
    max_attitude_error_deg: Vec3 = field(
        default=(20.0, 20.0, 45.0),
        metadata=spec(
            gt=0,
            doc="deg per axis [roll, pitch, yaw]: a pass whose measured attitude stays this "
            "far from the reference for max_attitude_error_s ends at once (strayed)",
        ),
    )
    max_attitude_error_s: float = field(
        default=0.2, metadata=spec(gt=0, le=5, doc="s: how long the error must persist")
    )
    min_altitude_m: float = field(
        default=1.5,
        metadata=spec(ge=0, doc="m above home: a pass that sinks below this ends at once"),
    )
    hands_off_modes: tuple[str, ...] = field(
        default=(
            "STABILIZE",
            "ACRO",
            "ALT_HOLD",
            "LOITER",
            "POSHOLD",
            "BRAKE",
            "RTL",
            "SMART_RTL",
            "LAND",
            "AUTO",
            "DRIFT",
            "SPORT",
        ),
        metadata=spec(
            doc="modes someone else switched to that the service leaves alone (the pilot "
            "flies, or the vehicle holds itself); any other foreign mode gets safe_mode"
        ),
    )

    def __post_init__(self) -> None:
        for key, names in (
            ("safe_mode", (self.safe_mode,)),
            ("hands_off_modes", self.hands_off_modes),
        ):
            for name in names:
                try:
                    mode_number(name)
                except ValueError as exc:
                    raise ValueError(f"{key}: {exc}") from None


@dataclass(frozen=True)
class PreflightConfig:
    """Waiting for a vehicle that is not ready to arm yet (its start-up: IMU, EKF, GPS,
    home), as a pilot does: arm once it can, give up only after ``ready_timeout_s``."""

    ready_timeout_s: float = field(
        default=120.0,
        metadata=spec(
            gt=0,
            le=3600,
            doc="how long mode change, arming and take-off wait for refusals that clear "
            "by themselves (ArduCopter 4.7's SITL first arms 41.7 s after boot)",
        ),
    )
    retry_s: float = field(
        default=2.0,
        metadata=spec(gt=0, le=60, doc="between asking the vehicle again while it is not ready"),
    )
    status_rate_hz: float = field(
        default=2.0,
        metadata=spec(gt=0, le=50, doc="SYS_STATUS, EKF_STATUS_REPORT and GPS_RAW_INT, Hz"),
    )


@dataclass(frozen=True)
class FlyConfig:
    """How ``solo-ilc fly`` flies a run: the reset between passes, timeouts, stopping."""

    pass_mode: Literal["GUIDED", "GUIDED_NOGPS"] = field(
        default="GUIDED",
        metadata=spec(
            doc="mode the pass is flown in; GUIDED needs no mode change between the reset "
            "(position target) and the pass (attitude targets)"
        ),
    )
    takeoff_altitude: float | None = field(
        default=None, metadata=spec(gt=0, le=120, doc="m; None: the pass's start altitude")
    )
    position_rate_hz: float = field(
        default=10.0, metadata=spec(gt=0, le=50, doc="LOCAL/GLOBAL_POSITION streams, Hz")
    )
    heartbeat_rate_hz: float = field(
        default=10.0,
        metadata=spec(
            ge=0,
            le=50,
            doc="HEARTBEAT asked for at this rate on our link (0: the vehicle's own 1 Hz). "
            "ArduCopter announces a mode change with a heartbeat at once but a disarm only "
            "in its next one: at 1 Hz a pass flies on up to a second after a disarm",
        ),
    )
    reset_tolerance_m: float = field(
        default=0.3, metadata=spec(gt=0, doc="distance from the start point that counts as there")
    )
    settle_speed: float = field(default=0.15, metadata=spec(gt=0, doc="m/s"))
    settle_lean_deg: float = field(default=1.0, metadata=spec(gt=0))
    settle_rate_dps: float = field(default=3.0, metadata=spec(gt=0))
    settle_yaw_deg: float = field(default=3.0, metadata=spec(gt=0))
    settle_s: float = field(
        default=1.0, metadata=spec(ge=0, doc="all settle conditions held this long")
    )
    reset_timeout_s: float = field(default=180.0, metadata=spec(gt=0))
    takeoff_timeout_s: float = field(default=60.0, metadata=spec(gt=0))
    rate_check_s: float = field(
        default=2.0, metadata=spec(gt=0, doc="ATTITUDE measured this long before the first pass")
    )
    flush_interval_s: float = field(
        default=1.0, metadata=spec(gt=0, doc="log chunk flush period (a crash loses at most this)")
    )
    stop_itae: Vec3 | None = field(
        default=None,
        metadata=spec(
            gt=0, doc="Remark 2: learning stops once every axis's ITAE (deg s^2) is at or below"
        ),
    )
    divergence_ratio: float = field(
        default=1.5,
        metadata=spec(
            gt=1,
            doc="learning stops (and the run) when a pass's total ITAE exceeds this many "
            "times the first pass's: learning made it worse",
        ),
    )
    divergence_floor: float = field(
        default=1.0,
        metadata=spec(
            ge=0,
            doc="deg s^2: a pass whose total ITAE is below this is not judged by the ratio: "
            "on a 40 s pass it is 0.001 deg of error on average, where a ratio of ITAEs says "
            "nothing (over the paper's modelled loop a waypoint pass 0 tracks to 0.0002 and "
            "the reference a learned path correction brings takes pass 1 to 0.065)",
        ),
    )
    learn_aborted: bool = field(
        default=False, metadata=spec(doc="learn from aborted passes too (their flown part)")
    )
    learn_path: bool = field(
        default=True,
        metadata=spec(
            doc="a waypoint mission learns its flown path too (path:); false: attitude only, "
            "the paper's protocol"
        ),
    )


@dataclass(frozen=True)
class ArduCopterProfile:
    """Learning over ArduCopter's own attitude loop: overrides of ``controller`` (None keeps
    the controller's value), which axes learn, and the identification that comes first."""

    c: Vec3 | None = field(default=None, metadata=spec(gt=0))
    mu: float | None = field(default=None, metadata=spec(gt=0))
    lam: float | None = field(default=None, metadata=spec(gt=0, lt=2, key="lambda"))
    u_ilc_limit: float | None = field(default=None, metadata=spec(gt=0))
    learning_lead: int | None = field(default=None, metadata=spec(ge=0, le=50))
    qfilter_hz: float | None = field(default=None, metadata=spec(gt=0))
    learn_axes: LearnAxes = field(
        default="filtered",
        metadata=spec(
            doc="moving: an axis whose reference does not move does not learn (its S is "
            "second-difference noise); filtered: it learns with still_lambda and "
            "still_qfilter_hz; all: every axis learns alike"
        ),
    )
    still_lambda: float = field(
        default=0.2,
        metadata=spec(
            gt=0,
            lt=2,
            doc="learn_axes filtered: eq. (60)'s gain on an axis whose reference does not move",
        ),
    )
    still_qfilter_hz: float = field(
        default=1.5,
        metadata=spec(gt=0, doc="learn_axes filtered: the Q-filter cutoff on such an axis, Hz"),
    )
    rates: Rates = field(
        default="difference",
        metadata=spec(
            doc="what S is computed from: the angles' forward difference (what the reference's "
            "x2d is; with gyro rates, S = 0 leaves an error learning cannot remove) or the "
            "measured rates"
        ),
    )
    qfilter_edges: QEdges = field(
        default="tapered",
        metadata=spec(
            doc="how learning treats a pass's first and last samples: tapered (Gustafsson's "
            "ends, and the step faded in and out over 0.4 periods of the Q cutoff, where "
            "the differenced angles' noise is not filtered away) or gustafsson (the filter "
            "alone); odd (filtfilt's odd extension) leaves them nearly raw, and sensor "
            "noise then walks the learned term there pass by pass"
        ),
    )
    learning_gain: LearningGain = field(
        default="noise-adaptive",
        metadata=spec(
            doc="fixed: every pass learns with lambda; noise-adaptive: lambda times the "
            "share of the pass's S the last pass predicts (control.noise_gain), so noise "
            "that does not repeat is not learned into u_ilc at the floor"
        ),
    )
    excitation_lean_deg: float = field(
        default=4.0,
        metadata=spec(gt=0, le=15, doc="lean budget of the identification multisine, deg"),
    )
    excitation_yaw_deg: float = field(
        default=2.0, metadata=spec(gt=0, le=15, doc="its yaw swing, deg")
    )
    excitation_s: float = field(
        default=20.0, metadata=spec(ge=10, le=120, doc="its multisine part, s (plus settling)")
    )
    predict_delay: bool = field(
        default=True,
        metadata=spec(
            doc="aim each target at the sample it will reach the vehicle at, as the last "
            "TIMESYNC answer measured it (IlsmcLaw.step's ahead; 0 over a link that is "
            "not late): over the Solo Wi-Fi profile pass 0's ITAE falls 5.5x. The "
            "paper's loop never predicts"
        ),
    )

    def check_still_axes(self, lam: float, qfilter_hz: float | None) -> None:
        """With ``learn_axes: filtered`` a still axis learns no harder than the others
        (``lam``, ``qfilter_hz``: the profile's effective values), so the learning margin
        checked at those holds for it too: |1 - l x| is convex in l and 1 at l = 0, and a
        lower cutoff's |Q| is lower at every frequency."""
        if self.learn_axes != "filtered":
            return
        if self.still_lambda > lam:
            raise ValueError(
                f"still_lambda: must be at most lambda ({lam:g}), got {self.still_lambda:g}"
            )
        if qfilter_hz is not None and self.still_qfilter_hz > qfilter_hz:
            raise ValueError(
                f"still_qfilter_hz: must be at most qfilter_hz ({qfilter_hz:g}), got "
                f"{self.still_qfilter_hz:g}"
            )

    def overrides(self) -> dict[str, Any]:
        """The ``controller`` fields this profile replaces (ControllerConfig names)."""
        names = ("c", "mu", "lam", "u_ilc_limit", "learning_lead", "qfilter_hz")
        return {n: getattr(self, n) for n in names if getattr(self, n) is not None}
