"""``fly --live``: a lockstep run on the bundled simulator served over Foxglove's WebSocket
protocol, watched by two viewers (``foxglove.websocket.v1``, which foxglove-sdk's server
only accepts under its new name ``foxglove.sdk.v1``; the ``websockets`` package):
one reads everything, one subscribes and then never reads. The pass log of the same run
is checked against Foxglove's published JSON Schemas (npm's @foxglove/schemas, dumped by
the Makefile into .venv/foxglove-schemas.json)."""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from service_harness import fly_run, options

from solo_ilc.cli import main
from solo_ilc.configio import ConfigError
from solo_ilc.log import names, read_iteration_log
from solo_ilc.replay import replay_mcap
from solo_ilc.service.fly_command import add_arguments
from solo_ilc.service.live import BoundedQueue, LiveAddress, LiveServer
from solo_ilc.service.live_viewer import Viewer
from solo_ilc.service.run_report import RunReport
from solo_ilc.service.runner import RunHooks
from tests.intrusion.proc_sockets import inet_sockets

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = Path(os.environ.get("SOLO_ILC_FOXGLOVE_SCHEMAS", REPO / ".venv/foxglove-schemas.json"))
HOME = (-35.363261, 149.165230)
# A 10 m leg north and back at 10 m: a planned path, a flown one, a map fix, in ~15 s.
LEG = f"""QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t{HOME[0]:.8f}\t{HOME[1]:.8f}\t584.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.0\t1
2\t0\t3\t16\t0\t0\t0\t0\t{HOME[0] + 10 / 111320:.8f}\t{HOME[1]:.8f}\t10.0\t1
3\t0\t3\t16\t0\t0\t0\t0\t{HOME[0]:.8f}\t{HOME[1]:.8f}\t10.0\t1
"""
WELL_KNOWN = {
    names.TOPIC_TF: "foxglove.FrameTransform",
    names.TOPIC_PATH_PLANNED: "foxglove.PosesInFrame",
    names.TOPIC_PATH_FLOWN: "foxglove.PosesInFrame",
    names.TOPIC_FIX: "foxglove.LocationFix",
    names.TOPIC_LOG: "foxglove.Log",
}


class ViewerThread:
    """A viewer on its own event loop and thread, as a separate app would be."""

    def __init__(self, url: str, *, reading: bool) -> None:
        self.viewer = Viewer(reading=reading)
        self.loop = asyncio.new_event_loop()
        self.stop = asyncio.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, args=(url,), daemon=True)
        self.thread.start()

    def _run(self, url: str) -> None:
        try:
            self.loop.run_until_complete(self.viewer.run(url, self.stop))
        except BaseException as exc:
            self.error = exc

    def close(self) -> None:
        self.loop.call_soon_threadsafe(self.stop.set)
        self.thread.join(10)
        assert self.error is None, repr(self.error)


class Watched:
    def __init__(self) -> None:
        self.viewers: list[ViewerThread] = []
        self.port = 0
        self.listening: list[Any] = []
        self.samples_mid_pass = 0

    def on_live(self, server: LiveServer) -> None:
        self.port = server.port
        self.viewers = [ViewerThread(server.url, reading=r) for r in (True, False)]

    def on_sample(self, j: int, k: int, s: Any) -> None:
        if k == 300:  # well inside the pass: what the viewer has by now came while it flew
            reader = self.viewers[0].viewer
            self.samples_mid_pass = len(reader.messages.get(names.TOPIC_SAMPLE, []))
            self.listening = inet_sockets(os.getpid())


@pytest.fixture(scope="module")
def watched(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[RunReport, Watched]]:
    tmp_path = tmp_path_factory.mktemp("live")
    mission = tmp_path / "leg.waypoints"
    mission.write_text(LEG)
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    live = parser.parse_args(["--live", ":0"]).live  # the CLI's address, host left out
    w = Watched()
    opts = options(tmp_path, mission, live=live)
    try:
        report = fly_run(opts, RunHooks(on_live=w.on_live, on_sample=w.on_sample))
    finally:
        for v in w.viewers:
            v.close()
    yield report, w


def test_the_live_default_is_foxgloves_port_on_loopback() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    a = parser.parse_args(["--live"]).live
    assert (a.host, a.port) == ("127.0.0.1", 8765)
    assert parser.parse_args([]).live is None
    b = parser.parse_args(["--live", "0.0.0.0:9000"]).live
    assert (b.host, b.port) == ("0.0.0.0", 9000)


def test_the_server_listens_on_loopback_only(watched: tuple[RunReport, Watched]) -> None:
    _, w = watched
    mine = [s for s in w.listening if s.proto.startswith("tcp") and s.port == w.port]
    assert [(s.host, s.state) for s in mine] == [("127.0.0.1", "LISTEN")] + [
        ("127.0.0.1", "ESTABLISHED")
    ] * (len(mine) - 1), [str(s) for s in mine]
    assert len(mine) == 3  # the listener and the two viewers' connections


def test_a_viewer_decodes_the_pass_while_it_flies(watched: tuple[RunReport, Watched]) -> None:
    report, w = watched
    (p,) = report.passes
    assert p.outcome == "completed", p.reason
    assert w.samples_mid_pass > 0  # samples came before the pass ended
    viewer = w.viewers[0].viewer
    assert viewer.subprotocol == "foxglove.sdk.v1"
    ch = viewer.channels
    for topic, schema_name in {names.TOPIC_SAMPLE: names.SCHEMA_SAMPLE, **WELL_KNOWN}.items():
        assert ch[topic]["schemaName"] == schema_name
        assert (ch[topic]["encoding"], ch[topic]["schemaEncoding"]) == ("json", "jsonschema")
    assert not [t for t in ch if t.startswith("/mavlink/")]
    log = read_iteration_log(p.log)
    by_k = {int(k): i for i, k in enumerate(log.samples.k)}
    got = viewer.messages[names.TOPIC_SAMPLE]
    assert len(got) > 0.9 * len(log.samples)  # a reading viewer gets (nearly) every sample
    check = _validator(json.loads(ch[names.TOPIC_SAMPLE]["schema"]))
    for t, payload in got:
        doc = json.loads(payload)
        check.validate(doc)
        i = by_k[doc["k"]]
        assert t == round(log.samples.log_time[i] * 1e9)
        for key in ("x1", "x_d", "u_eq", "u_ilc", "u_hat"):
            assert doc[key] == getattr(log.samples, key)[i].tolist(), key
    for topic in WELL_KNOWN:
        check = _validator(json.loads(ch[topic]["schema"]))
        assert viewer.messages[topic], topic
        for _, payload in viewer.messages[topic]:
            check.validate(json.loads(payload))
    (metrics,) = viewer.messages[names.TOPIC_PASS]
    row = json.loads(metrics[1])
    # sent as the pass ended: before it was learned from
    assert row == json.loads(json.dumps(p.as_json())) | {"learned": None, "learning_gain": None}
    assert row["itae"] == p.itae and row["live_dropped"] == p.live_dropped


def test_a_viewer_that_never_reads_does_not_hold_the_pass(
    watched: tuple[RunReport, Watched],
) -> None:
    report, w = watched
    (p,) = report.passes
    assert p.outcome == "completed" and p.missing == 0, p.reason
    assert isinstance(p.live_dropped, int)  # counted (what our queue dropped)
    stalled = sum(len(m) for m in w.viewers[1].viewer.messages.values())
    read = sum(len(m) for m in w.viewers[0].viewer.messages.values())
    assert stalled < read / 10  # it really stopped reading


def _validator(schema: dict[str, Any]) -> Any:
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


def _published() -> dict[str, Any]:
    if not SCHEMAS.exists():
        pytest.fail(f"{SCHEMAS} missing: `make {SCHEMAS.relative_to(REPO)}` installs it")
    return dict(json.loads(SCHEMAS.read_text()))


def test_every_well_known_message_in_the_log_validates_against_foxgloves_schemas(
    watched: tuple[RunReport, Watched],
) -> None:
    report, _ = watched
    published = {name: _validator(s) for name, s in _published().items()}
    seen: dict[str, int] = {}
    with open(report.passes[0].log, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            assert WELL_KNOWN[channel.topic] == schema.name
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            doc = json.loads(message.data)
            published[schema.name.removeprefix("foxglove.")].validate(doc)
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
    assert set(seen) == set(WELL_KNOWN), seen
    assert seen[names.TOPIC_PATH_PLANNED] == 1
    assert seen[names.TOPIC_TF] >= len(read_iteration_log(report.passes[0].log).samples)


def test_live_without_the_extra_is_refused_naming_the_install(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['foxglove'] = None; from solo_ilc.cli import main; "
        f"sys.exit(main(['fly', '--live', '--run', {str(tmp_path / 'run')!r}]))"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2, r.stderr
    assert "pip install solo-ilc[live]" in r.stderr
    assert not (tmp_path / "run").exists()  # refused before anything started


def test_a_port_already_taken_is_refused_naming_it(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(ConfigError, match=f"--live: 127.0.0.1:{port}: cannot serve: .*in use"):
            LiveServer(LiveAddress(port=port))


def test_a_full_queue_drops_and_counts_without_blocking() -> None:
    q = BoundedQueue(3)
    for i in range(5):
        q.put(i)  # nobody drains: the last two are dropped, the producer never waits
    assert q.dropped == 2
    assert [q.get() for _ in range(3)] == [0, 1, 2]


def test_drops_are_counted_per_pass() -> None:
    server = LiveServer(LiveAddress(port=0), capacity=4)
    drained = server.queue
    try:
        server.channel("/t", "t", b"{}")
        server.queue = BoundedQueue(2)  # one nobody drains: as a drain thread starved
        for _ in range(5):
            server.message("/t", b"{}", 0)
        assert server.take_dropped() == 3
        server.message("/t", b"{}", 0)
        assert server.take_dropped() == 1  # this pass's only
    finally:
        server.queue = drained
        server.close()


def _tiles(node: Any) -> Iterator[str]:
    if isinstance(node, str):
        yield node
    else:
        yield from _tiles(node["first"])
        yield from _tiles(node["second"])


def test_the_layout_shows_what_a_pass_log_has(watched: tuple[RunReport, Watched]) -> None:
    """docs/foxglove-layout.json: every panel placed, every topic one a waypoint pass log
    carries, every plotted field in that channel's schema (a renamed field breaks this)."""
    report, _ = watched
    layout = json.loads((REPO / "docs" / "foxglove-layout.json").read_text())
    panels = layout["configById"]
    assert sorted(_tiles(layout["layout"])) == sorted(panels)
    kinds = {p.partition("!")[0] for p in panels}
    assert {"3D", "map", "Plot", "RawMessages", "Log"} <= kinds
    channels = read_iteration_log(report.passes[0].log).channels
    topics: set[str] = set()
    for pid, cfg in panels.items():
        topics |= set(cfg.get("topics", {}))
        topics |= {cfg[k] for k in ("followTopic", "topicToRender", "topicPath") if k in cfg}
        for series in cfg.get("paths", []):
            topic, _, field = series["value"].partition(".")
            name, _, index = field.partition("[")
            props = json.loads(channels[topic].schema)["properties"]
            assert name in props, (pid, series["value"])
            assert int(index.rstrip("]")) < props[name]["maxItems"], series["value"]
            topics.add(topic)
    assert topics <= set(channels), topics - set(channels)
    assert {names.TOPIC_PATH_PLANNED, names.TOPIC_PATH_FLOWN, names.TOPIC_FIX} <= topics


def _without_foxglove(src: str, dst: Path) -> None:
    """``src`` as a log from before the well-known channels: everything but /foxglove/*."""
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start()
        ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic.startswith("/foxglove/"):
                continue
            if channel.id not in ids:
                sid = 0 if schema is None else w.register_schema(
                    schema.name, schema.encoding, schema.data
                )  # fmt: skip
                ids[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid)
            w.add_message(ids[channel.id], message.log_time, message.data, message.publish_time)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for a in reader.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        w.finish()


def test_replay_and_report_read_logs_with_and_without_the_new_channels(
    watched: tuple[RunReport, Watched], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    report, _ = watched
    (p,) = report.passes
    old = tmp_path / "iter-0000.mcap"
    _without_foxglove(p.log, old)
    new_log, old_log = read_iteration_log(p.log), read_iteration_log(old)
    assert any(t.startswith("/foxglove/") for t in new_log.channels)
    assert not any(t.startswith("/foxglove/") for t in old_log.channels)
    assert new_log.complete and old_log.complete
    for key in ("k", "x1", "u_hat", "u_ilc"):
        np.testing.assert_array_equal(getattr(new_log.samples, key), getattr(old_log.samples, key))
    assert new_log.events == old_log.events
    assert new_log.path_track is not None and old_log.path_track is not None
    np.testing.assert_array_equal(new_log.path_track.position, old_log.path_track.position)
    assert p.learned is not None
    learned = np.load(p.learned)["u_ilc"]
    for log in (p.log, str(old)):
        np.testing.assert_array_equal(replay_mcap([log]).feedforward.u_ilc, learned)
    rows = []
    for log, out in ((p.log, "new"), (str(old), "old")):
        assert main(["report", log, "--out", str(tmp_path / out), "--json"]) == 0
        rows.append(json.loads(capsys.readouterr().out)["passes"])
    assert [r["itae"] for r in rows[0]] == [r["itae"] for r in rows[1]]
    assert rows[0][0]["itae"] == pytest.approx(p.itae, rel=1e-12)
