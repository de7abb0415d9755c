"""Bench section ``replay``: a 10-minute pass at 100 Hz replayed into the next feedforward,
beside pymavlink's own parsing of the same file, in the same run.

- MCAP: a pass flown in-process (``synthetic.fly_logged_pass``: 60,000 samples, each with
  its ATTITUDE in and SET_ATTITUDE_TARGET out) replayed end to end (read, check, eq. (60)).
  Baseline: pymavlink parsing the file's raw MAVLink frames (both directions), held in
  memory: what any replay must at least do if it re-parsed the wire. Target (issue 12):
  replay at least 3x faster than that parse. Beside it, the reading alone through the
  summary's indexes (what replay does) and through the linear walk (what a cut or
  doubtful log gets).
- DataFlash: ATT and RATE at 100 Hz (120,000 records) replayed end to end (DFReader's index,
  decoding, resampling, identification, eq. (60)). Baseline: DFReader opening the file
  and ``recv_match`` over the same ATT and RATE records, message by message.

``--quick`` uses a one-minute log (the ratios hold; the absolute times shrink).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

from solo_ilc.bench.registry import BenchOptions, BenchRow, register
from solo_ilc.config import load_config
from solo_ilc.log import Feedforward, controller_digest, read_iteration_log, read_selected
from solo_ilc.log.iteration_reader import read_linear
from solo_ilc.mission import load_mission

RATE_HZ = 100.0
_PROFILE = """name: bench-{minutes}min
duration: {seconds}
ramp_in: 2.5
ramp_out: 2.5
roll:
  sines: [{{amplitude: 8.0, hz: 0.4}}]
pitch:
  sines: [{{amplitude: 6.0, hz: 0.25, phase: 40.0}}]
"""


def _best(fn: object, repeats: int) -> float:
    """Least wall time of ``repeats`` calls (the least disturbed by other work)."""
    assert callable(fn)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _mcap_rows(folder: Path, seconds: float, reps: int, label: str) -> list[BenchRow]:
    from pymavlink.dialects.v20 import ardupilotmega  # noqa: PLC0415

    from solo_ilc.replay.mcap_replay import REPLAY_READ, replay_mcap  # noqa: PLC0415
    from solo_ilc.replay.synthetic import fly_logged_pass, paper_learner  # noqa: PLC0415

    cfg = load_config()
    profile = folder / "bench.yaml"
    profile.write_text(_PROFILE.format(minutes=round(seconds / 60), seconds=seconds))
    mission = load_mission(profile, 1.0 / RATE_HZ)
    learner = paper_learner(mission, cfg, inertia_scale=1.0)
    ff = Feedforward.zeros(
        mission.reference, mission.digest, controller_sha256=controller_digest(learner)
    )
    path = folder / "iter-0000.mcap"
    fly_logged_pass(path, mission, learner, ff, cfg)
    frames = b"".join(f.data for f in read_iteration_log(path, decode_mavlink=False).raw)

    def parse() -> None:
        parser = ardupilotmega.MAVLink(None)
        parser.robust_parsing = True
        parser.parse_buffer(frames)

    base = _best(parse, reps)
    value = _best(lambda: replay_mcap([path]), reps)
    indexed = _best(lambda: read_selected(path, REPLAY_READ), reps)
    linear = _best(lambda: read_linear(path, REPLAY_READ), reps)
    n = mission.n
    size = path.stat().st_size / 1e6
    return [
        BenchRow(
            "replay",
            f"MCAP {label} at 100 Hz: replay to u_ilc_(j+1)",
            value,
            "s",
            baseline=base,
            baseline_name=f"pymavlink parse of its {2 * n} frames",
            target=base / 3.0,
            note=f"{base / value:.2f}x faster than the parse (target 3x); {n} samples, "
            f"{size:.1f} MB",
        ),
        BenchRow(
            "replay",
            f"MCAP {label}: of which reading the log (indexes)",
            indexed,
            "s",
            baseline=value,
            baseline_name="the whole replay",
            note="read_selected: summary and data CRCs, the /ilc/* and TIMESYNC messages",
        ),
        BenchRow(
            "replay",
            f"MCAP {label}: the same read by the linear walk",
            linear,
            "s",
            baseline=indexed,
            baseline_name="through the indexes",
            note="read_linear: every record (a cut or doubtful log is read this way)",
        ),
        BenchRow("replay", f"MCAP {label}: replay throughput", n / value, "samples/s"),
    ]


def _bin_rows(folder: Path, seconds: float, reps: int, label: str) -> list[BenchRow]:
    from pymavlink import mavutil  # noqa: PLC0415

    from solo_ilc.replay.inputs import replay_logs  # noqa: PLC0415
    from solo_ilc.replay.synthetic import simulated_flight, write_bin  # noqa: PLC0415

    path = write_bin(
        folder / "flight.bin",
        simulated_flight(seconds, RATE_HZ),
        params={"ATC_ANG_RLL_P": 9.5, "ATC_ANG_PIT_P": 8.0, "ATC_ANG_YAW_P": 7.0},
    )
    records = 0

    def dfreader() -> None:
        nonlocal records
        log = mavutil.mavlink_connection(str(path))
        records = 0
        while log.recv_match(type=["ATT", "RATE"]) is not None:
            records += 1
        log.close()

    base = _best(dfreader, reps)
    value = _best(lambda: replay_logs([path]), reps)
    size = path.stat().st_size / 1e6
    return [
        BenchRow(
            "replay",
            f".bin {label} at 100 Hz: replay to u_ilc_(j+1)",
            value,
            "s",
            baseline=base,
            baseline_name=f"DFReader recv_match of its {records} ATT/RATE records",
            note=f"{size:.1f} MB",
        ),
        BenchRow("replay", f".bin {label}: replay throughput", records / value, "records/s"),
    ]


@register("replay")
def replay_section(opts: BenchOptions) -> list[BenchRow]:
    seconds = 60.0 if opts.quick else 600.0
    label = f"{round(seconds / 60)} min"
    reps = opts.reps(3, 1)
    with tempfile.TemporaryDirectory(prefix="solo-ilc-bench-replay-") as d:
        folder = Path(d)
        return _mcap_rows(folder, seconds, reps, label) + _bin_rows(folder, seconds, reps, label)
