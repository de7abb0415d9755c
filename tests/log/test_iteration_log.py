"""The MCAP iteration log: read back with the mcap library itself (channels, schemas on
every channel, summary, metadata, attachments), round trip through our reader, and the
proof that the file holds everything: replay recomputes the online feedforward exactly."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from pass_fixture import (
    FlownPass,
    first_feedforward,
    fly_pass,
    fly_sine_pass,
    make_learner,
)
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from solo_ilc.configio import ConfigError
from solo_ilc.log import (
    IterationLogWriter,
    PassHeader,
    controller_digest,
    log_path,
    names,
    parse_raw_frames,
    read_iteration_log,
)
from solo_ilc.log.learning_record import learner_from_mapping


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> FlownPass:
    return fly_sine_pass(tmp_path_factory.mktemp("run"), frozenset({7, 8, 9, 400}))


def test_the_mcap_library_reads_every_channel_with_a_schema(flown: FlownPass) -> None:
    with open(flown.path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        topics = {ch.topic: ch for ch in summary.channels.values()}
        expected = {
            names.TOPIC_SAMPLE: ("json", "jsonschema"),
            names.TOPIC_EVENT: ("json", "jsonschema"),
            "/mavlink/in/ATTITUDE": ("json", "jsonschema"),
            "/mavlink/out/SET_ATTITUDE_TARGET": ("json", "jsonschema"),
            "/mavlink/in/raw": ("mavlink", "mavlink"),
            "/mavlink/out/raw": ("mavlink", "mavlink"),
            # Foxglove's well-known scene (no planned path: an attitude profile)
            names.TOPIC_TF: ("json", "jsonschema"),
            names.TOPIC_PATH_FLOWN: ("json", "jsonschema"),
            names.TOPIC_FIX: ("json", "jsonschema"),
            names.TOPIC_LOG: ("json", "jsonschema"),
            # /ilc/sample again as binary rows, for readers (log.sample_block); its schema
            # record is the row layout in JSON
            names.TOPIC_SAMPLE_BLOCK: ("x-solo-ilc-rows", "x-solo-ilc-layout"),
        }
        assert set(topics) == set(expected)
        for topic, (enc, schema_enc) in expected.items():
            ch = topics[topic]
            assert ch.message_encoding == enc
            assert ch.schema_id != 0  # PlotJuggler refuses a channel without a schema
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == schema_enc
            json.loads(schema.data)  # JSON Schema, or the raw channels' JSON note
        n_samples = flown.mission.n - 4
        assert stats.channel_message_counts[topics[names.TOPIC_SAMPLE].id] == n_samples
        assert stats.channel_message_counts[topics["/mavlink/in/raw"].id] == n_samples
        assert stats.chunk_count >= 19  # one chunk per second of a 20 s pass
        assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert set(meta) == {
            names.META_PASS, names.META_CONFIG, names.META_MISSION, names.META_LEARNING,
            names.META_VEHICLE, names.META_OUTCOME,
        }  # fmt: skip
        assert json.loads(meta[names.META_OUTCOME]["outcome"]) == "completed"
        assert json.loads(meta[names.META_MISSION]["reference_sha256"]) == flown.mission.digest
        att = {a.name: a.data for a in reader.iter_attachments()}
        ff_file = flown.path.parent / "feedforward-0000.npz"
        assert att[names.ATTACH_FEEDFORWARD] == ff_file.read_bytes()
        assert att["mission/solo-sine.yaml"] == flown.mission.source_bytes
        # Every sample message holds what the JSON Schema says it holds.
        sample_schema = json.loads(summary.schemas[topics[names.TOPIC_SAMPLE].schema_id].data)
        for _, _, msg in reader.iter_messages(topics=[names.TOPIC_SAMPLE]):
            assert set(json.loads(msg.data)) == set(sample_schema["required"])
            break


def test_our_reader_returns_typed_arrays_events_and_frames(flown: FlownPass) -> None:
    log = read_iteration_log(flown.path)
    assert log.complete and log.reason == ""
    s = log.samples
    n = flown.mission.n
    assert len(s) == n - 4
    assert s.x1.shape == (n - 4, 3) and s.u_hat.dtype == np.float64 and s.saturated.dtype == bool
    assert set(range(n)) - set(s.k.tolist()) == {7, 8, 9, 400}  # gaps stay gaps
    np.testing.assert_array_equal(s.x_d, flown.mission.reference.x1d[s.k])
    np.testing.assert_array_equal(s.t, s.k * flown.mission.dt)
    assert np.all(np.isnan(s.S_prev[0])) and np.all(np.isnan(s.S_prev[s.k == 10]))
    assert np.all(np.isfinite(s.S_prev[s.k == 11]))
    assert [e.kind for e in log.events] == ["pass_start", "pass_stop"]
    assert log.events[0].time_boot_ms == 60_000
    assert log.outcome is not None and log.outcome["missing"] == 4
    assert log.iteration == 0
    # Raw frames are byte for byte what crossed the link, in order.
    assert [f.data for f in log.raw if f.direction == "in"] == flown.received
    assert [f.data for f in log.raw if f.direction == "out"] == flown.sent
    # ... and re-parse into the messages that were logged decoded.
    reparsed = parse_raw_frames([f for f in log.raw if f.direction == "in"])
    decoded = [m for m in log.mavlink if m.direction == "in"]
    assert len(reparsed) == len(decoded) == n - 4
    for msg, rec in zip(reparsed, decoded, strict=True):
        assert rec.msg_type == msg.get_type() == "ATTITUDE"
        assert rec.fields["time_boot_ms"] == msg.time_boot_ms and rec.fields["roll"] == msg.roll
    out = [m for m in log.mavlink if m.direction == "out"]
    assert out[0].fields["_header"]["sysid"] == 255 and len(out[0].fields["q"]) == 4


def test_replay_from_the_file_equals_the_online_feedforward(flown: FlownPass) -> None:
    online, s_online = flown.learner.next_feedforward(flown.x1, flown.x2, flown.valid)
    log = read_iteration_log(flown.path, decode_mavlink=False)
    offline, s_offline = log.learner().next_feedforward(*log.pass_grid())
    np.testing.assert_array_equal(offline, online)  # exact, not approximately
    np.testing.assert_array_equal(s_offline, s_online)
    assert np.max(np.abs(online)) > 1e-4  # and there was something to learn


def test_the_rates_s_was_computed_from_are_recorded_and_replayed(
    flown: FlownPass, tmp_path: Path
) -> None:
    learner = dataclasses.replace(flown.learner, rates="difference")
    ff = first_feedforward(flown.mission, learner)
    p = fly_pass(tmp_path / "iter-0000.mcap", flown.mission, learner, ff, drop=frozenset({7, 400}))
    log = read_iteration_log(p.path, decode_mavlink=False)
    assert log.meta(names.META_LEARNING)["rates"] == "difference"
    replayed = log.learner()
    assert replayed.rates == "difference"
    assert controller_digest(replayed) == ff.controller_sha256 != controller_digest(flown.learner)
    online, _ = learner.next_feedforward(p.x1, p.x2, p.valid)
    offline, _ = replayed.next_feedforward(*log.pass_grid())
    np.testing.assert_array_equal(offline, online)  # exact
    measured, _ = flown.learner.next_feedforward(p.x1, p.x2, p.valid)
    assert not np.array_equal(offline, measured), "the choice made no difference here"


def test_a_learning_record_without_rates_is_an_older_log_learned_from_measured_rates(
    flown: FlownPass,
) -> None:
    log = read_iteration_log(flown.path, decode_mavlink=False)
    record = dict(log.meta(names.META_LEARNING))
    assert record.pop("rates") == "measured"
    older = learner_from_mapping(record, flown.mission.reference, log.feedforward.u_ilc, "old")
    assert older.rates == "measured"
    # the digest of a "measured" setup leaves the field out: older feedforward files fit
    assert controller_digest(older) == flown.feedforward.controller_sha256
    with pytest.raises(ConfigError, match=r"learning\.rates.*'gyro'"):
        learner_from_mapping(
            {**record, "rates": "gyro"}, flown.mission.reference, log.feedforward.u_ilc, "bad"
        )


def test_a_gain_and_cutoff_per_axis_and_the_q_ends_are_recorded_and_replayed(
    flown: FlownPass, tmp_path: Path
) -> None:
    learner = dataclasses.replace(
        flown.learner,
        qfilter_hz=5.0,
        axis_lam=(0.9, 0.9, 0.3),
        axis_qfilter_hz=(5.0, None, 2.0),
        qfilter_edges="gustafsson",
    )
    ff = first_feedforward(flown.mission, learner)
    p = fly_pass(tmp_path / "iter-0000.mcap", flown.mission, learner, ff, drop=frozenset({7, 400}))
    log = read_iteration_log(p.path, decode_mavlink=False)
    record = log.meta(names.META_LEARNING)
    assert record["axis_lambda"] == [0.9, 0.9, 0.3]
    assert record["axis_qfilter_hz"] == [5.0, None, 2.0]
    assert record["qfilter_edges"] == "gustafsson"
    replayed = log.learner()
    assert (replayed.axis_lam, replayed.axis_qfilter_hz) == (learner.axis_lam, (5.0, None, 2.0))
    assert replayed.qfilter_edges == "gustafsson"
    assert (
        controller_digest(replayed)
        == ff.controller_sha256
        != controller_digest(dataclasses.replace(learner, qfilter_edges="odd"))
    )
    online, _ = learner.next_feedforward(p.x1, p.x2, p.valid)
    offline, _ = replayed.next_feedforward(*log.pass_grid())
    np.testing.assert_array_equal(offline, online)  # exact
    scalar, _ = dataclasses.replace(learner, axis_lam=None).next_feedforward(p.x1, p.x2, p.valid)
    assert not np.array_equal(offline, scalar), "the per-axis gain made no difference here"
    for key, bad, match in (
        ("axis_lambda", [0.9, 0.3], r"learning\.axis_lambda.*list of 3"),
        ("axis_qfilter_hz", "2.0", r"learning\.axis_qfilter_hz.*list of 3"),
        ("qfilter_edges", "even", r"learning\.qfilter_edges.*'even'"),
    ):
        with pytest.raises(ConfigError, match=match):
            learner_from_mapping({**record, key: bad}, flown.mission.reference, ff.u_ilc, "bad")


def test_a_record_without_per_axis_fields_is_an_older_log_that_learned_every_axis_alike(
    flown: FlownPass,
) -> None:
    log = read_iteration_log(flown.path, decode_mavlink=False)
    record = dict(log.meta(names.META_LEARNING))
    assert (record.pop("axis_lambda"), record.pop("axis_qfilter_hz")) == (None, None)
    assert record.pop("qfilter_edges") == "odd"
    assert record.pop("noise_gain") is False
    older = learner_from_mapping(record, flown.mission.reference, log.feedforward.u_ilc, "old")
    assert (older.axis_lam, older.axis_qfilter_hz, older.qfilter_edges) == (None, None, "odd")
    assert older.noise_gain is False
    # the digest older versions computed (the record without iteration and a measured
    # rates) is still this setup's: feedforward files stored before still fit
    before = {k: v for k, v in record.items() if k not in ("iteration", "rates")}
    digest = hashlib.sha256(json.dumps(before, sort_keys=True).encode()).hexdigest()
    assert controller_digest(older) == digest == flown.feedforward.controller_sha256


def test_earlier_files_are_never_opened_for_writing(flown: FlownPass) -> None:
    before = flown.path.read_bytes()
    header = PassHeader("r", 0, flown.mission, flown.learner, flown.feedforward)
    with pytest.raises(FileExistsError):
        IterationLogWriter(flown.path, header, now=1.0)
    assert flown.path.read_bytes() == before
    assert log_path(flown.path.parent, 0).name == "iter-0000-retry1.mcap"
    assert log_path(flown.path.parent, 1).name == "iter-0001.mcap"


def test_the_writer_refuses_a_feedforward_the_learner_does_not_fly(
    tmp_path: Path, flown: FlownPass
) -> None:
    other = make_learner(flown.mission, np.full((flown.mission.n, 3), 0.01))
    header = PassHeader("r", 0, flown.mission, other, flown.feedforward)
    with pytest.raises(ValueError, match="must be the u_ilc the learner flies"):
        IterationLogWriter(tmp_path / "x.mcap", header, now=1.0)
    assert not (tmp_path / "x.mcap").exists()


def test_a_log_that_cannot_be_started_leaves_no_file(tmp_path: Path, flown: FlownPass) -> None:
    @dataclasses.dataclass(frozen=True)
    class Unrecordable:  # an inner-loop model the log cannot describe
        def gain(self) -> tuple[float, float, float]:
            return (1.0, 1.0, 1.0)

        def free_accel(self, x2: object, mem: object) -> tuple[float, float, float]:
            return (0.0, 0.0, 0.0)

    learner = dataclasses.replace(flown.learner, model=Unrecordable())
    header = PassHeader("r", 0, flown.mission, learner, flown.feedforward)
    with pytest.raises(ValueError, match="Unrecordable cannot be recorded"):
        IterationLogWriter(tmp_path / "x.mcap", header, now=1.0)
    assert list(tmp_path.iterdir()) == []


def test_an_exception_in_the_pass_is_recorded_as_the_outcome(
    tmp_path: Path, flown: FlownPass
) -> None:
    header = PassHeader("r", 0, flown.mission, flown.learner, flown.feedforward)
    with pytest.raises(RuntimeError), IterationLogWriter(tmp_path / "a.mcap", header, 1.0) as log:
        log.event("mode_change", "pilot took over: LOITER", 1.5, time_boot_ms=1500)
        raise RuntimeError("link lost")
    got = read_iteration_log(tmp_path / "a.mcap")
    assert got.complete
    assert got.outcome is not None and got.outcome["outcome"] == "aborted"
    assert got.outcome["reason"] == "RuntimeError: link lost"
    assert got.events[0].kind == "mode_change" and got.events[0].time_boot_ms == 1500
    with IterationLogWriter(tmp_path / "b.mcap", header, 1.0):
        pass
    outcome = read_iteration_log(tmp_path / "b.mcap").outcome
    assert outcome is not None and "closed without an outcome" in outcome["reason"]
    with IterationLogWriter(tmp_path / "c.mcap", header, 1.0) as log, pytest.raises(ValueError):
        log.event("exploded", "no such kind", 2.0)


def test_nan_fields_bad_frames_and_unknown_messages_are_logged_readably(
    tmp_path: Path, flown: FlownPass
) -> None:
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=191)
    cmd = gcs.command_long_encode(1, 1, 511, 0, 30, 20000, float("nan"), 0, 0, 0, 0)
    cmd.pack(gcs)
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    good = bytearray(cmd.get_msgbuf())
    good[-1] ^= 0xFF  # wrong CRC
    bad = parser.parse_buffer(bytes(good))[0]
    assert bad.get_type() == "BAD_DATA"
    header = PassHeader("r", 0, flown.mission, flown.learner, flown.feedforward)
    with IterationLogWriter(tmp_path / "odd.mcap", header, 1.0) as log:
        log.mavlink("out", cmd, 1.0)
        log.mavlink("in", bad, 1.1)
        unpacked = gcs.heartbeat_encode(6, 8, 0, 0, 0)
        with pytest.raises(ValueError, match="pack it before logging it"):
            log.mavlink("out", unpacked, 1.2)
        log.finish("completed")
    got = read_iteration_log(tmp_path / "odd.mcap")
    by_type = {m.msg_type: m for m in got.mavlink}
    assert by_type["COMMAND_LONG"].fields["param3"] is None  # NaN is not JSON: null
    assert by_type["COMMAND_LONG"].fields["param2"] == 20000.0
    assert bytes.fromhex(by_type["BAD_DATA"].fields["data"]) == bytes(good)
    assert [f.data for f in got.raw] == [bytes(cmd.get_msgbuf()), bytes(good)]
    assert "/mavlink/in/BAD_DATA" in got.channels
