"""A short pass flown the way the pass runner will: the paper's plant and PID stand in for
the vehicle, every sample goes through real pymavlink frames (ATTITUDE in,
SET_ATTITUDE_TARGET out) and into a real MCAP log."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from solo_ilc.control.ilsmc import IlsmcGains
from solo_ilc.control.inner_model import PaperCascadeModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.pid import PidGains, PidMemory, pid_output
from solo_ilc.control.plant import AttitudePlant
from solo_ilc.link.quaternion import from_euler
from solo_ilc.log import (
    Feedforward,
    IterationLogWriter,
    PassHeader,
    controller_digest,
    save_feedforward,
)
from solo_ilc.mission import MissionReference, load_mission

REPO = Path(__file__).resolve().parents[2]
DT = 0.02
INERTIA = (9.1e-3, 16.4e-3, 24.1e-3)
GAINS = PidGains(kp=(2.05, 3.69, 5.42), ki=(1.02, 1.85, 2.71), kd=(0.273, 0.492, 0.723))


@dataclass
class FlownPass:
    path: Path
    mission: MissionReference
    learner: IlsmcLearner
    feedforward: Feedforward
    x1: NDArray[np.float64]
    x2: NDArray[np.float64]
    valid: NDArray[np.bool_]
    sent: list[bytes]
    received: list[bytes]


def solo_sine() -> MissionReference:
    return load_mission(REPO / "missions" / "solo-sine.yaml", DT).anchored(0.25)


def make_learner(
    mission: MissionReference, u_ilc: NDArray[np.float64] | None = None
) -> IlsmcLearner:
    model = PaperCascadeModel(GAINS, tuple(1.2 * i for i in INERTIA), DT)  # type: ignore[arg-type]
    learner = IlsmcLearner(
        gains=IlsmcGains(c=(20.0, 20.0, 10.0), mu=10.0, lam=0.9),
        model=model,
        reference=mission.reference,
        u_ilc_limit=math.radians(30),
        lean_limit=math.radians(20),
    )
    if u_ilc is not None:
        learner.u_ilc = u_ilc
    return learner


def fly_pass(
    path: Path,
    mission: MissionReference,
    learner: IlsmcLearner,
    feedforward: Feedforward,
    *,
    drop: frozenset[int] = frozenset(),
    stop_after: int | None = None,
    flush_interval: float = 1.0,
    answer_ms: int | None = None,
) -> FlownPass:
    """Fly one pass; samples in ``drop`` are lost on the link (never logged); with
    ``stop_after`` the pass ends early (the writer is left open, as a crash would); with
    ``answer_ms`` the vehicle answers a TIMESYNC after each target, as if it had arrived
    that many ms after its sample (logged beside, not in ``received``)."""
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    rx = mavlink.MAVLink(None)
    plant = AttitudePlant(INERTIA, DT)
    header = PassHeader(
        run="test-run",
        iteration=feedforward.iteration,
        mission=mission,
        learner=learner,
        feedforward=feedforward,
        config={"controller": {"dt": DT, "lambda": 0.9}},
        vehicle={"sysid": 1, "params": {"ANGLE_MAX": 2000.0}},
    )
    n = mission.n
    x1s, x2s = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    valid = np.zeros(n, dtype=np.bool_)
    sent: list[bytes] = []
    received: list[bytes] = []
    x1, x2 = (0.0, 0.0, 0.25), (0.0, 0.0, 0.0)
    mem = PidMemory()
    u_hold = (0.0, 0.0, 0.25)
    boot_ms = 60_000
    log = IterationLogWriter(path, header, now=boot_ms / 1000, flush_interval=flush_interval)
    law = learner.law()
    log.event("pass_start", "pass 0 starts", boot_ms / 1000, time_boot_ms=boot_ms, k=0)
    for k in range(n if stop_after is None else stop_after):
        t_ms = boot_ms + round(k * DT * 1000)
        now = t_ms / 1000
        if k not in drop:
            att = vehicle.attitude_encode(t_ms, *x1, *x2)
            frame = bytes(att.pack(vehicle))
            msg = rx.parse_char(frame)
            received.append(frame)
            m1 = (msg.roll, msg.pitch, msg.yaw)
            m2 = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            s = law.step(k, m1, m2)
            q = list(from_euler(*s.u_hat))
            out = gcs.set_attitude_target_encode(t_ms, 1, 1, 0b111, q, 0, 0, 0, 0.5)
            sent.append(bytes(out.pack(gcs)))
            log.mavlink("in", msg, now)
            log.mavlink("out", out, now)
            log.sample(s, m1, m2, time_boot_ms=t_ms, thrust=0.5, now=now)
            if answer_ms is not None:
                ts1 = t_ms * 1_000_000
                answer = vehicle.timesync_encode((t_ms + answer_ms) * 1_000_000, ts1)
                answer.pack(vehicle)
                log.mavlink("in", answer, now)
            x1s[k], x2s[k], valid[k] = m1, m2, True
            u_hold = s.u_hat
        # The vehicle holds the last target through a lost sample, as ArduCopter does.
        e_hat = (u_hold[0] - x1[0], u_hold[1] - x1[1], u_hold[2] - x1[2])
        torque = pid_output(GAINS, mem, e_hat, DT)
        mem = mem.advance(e_hat)
        x1, x2 = plant.step(x1, x2, torque, (0.0, 0.0, 0.0))
        x1 = (float(np.float32(x1[0])), float(np.float32(x1[1])), float(np.float32(x1[2])))
        x2 = (float(np.float32(x2[0])), float(np.float32(x2[1])), float(np.float32(x2[2])))
    if stop_after is None:
        log.event("pass_stop", "done", (boot_ms + n * 20) / 1000, k=n - 1)
        log.finish("completed", "all samples flown")
        log.close()
    return FlownPass(path, mission, learner, feedforward, x1s, x2s, valid, sent, received)


def first_feedforward(mission: MissionReference, learner: IlsmcLearner) -> Feedforward:
    return Feedforward.zeros(
        mission.reference, mission.digest, controller_sha256=controller_digest(learner)
    )


def fly_sine_pass(run: Path, drop: frozenset[int]) -> FlownPass:
    """solo-sine flown from a zero feedforward (saved beside the log) into
    ``run/iter-0000.mcap``, the samples in ``drop`` lost."""
    mission = solo_sine()
    learner = make_learner(mission)
    ff = first_feedforward(mission, learner)
    save_feedforward(run, ff)
    return fly_pass(run / "iter-0000.mcap", mission, learner, ff, drop=drop)
