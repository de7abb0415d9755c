"""Names in an iteration log (channels, schemas, metadata, attachments): one place, so the
writer, the reader and docs/formats.md agree."""

from __future__ import annotations

from typing import Literal

Direction = Literal["in", "out"]  # received from / sent to the vehicle

FORMAT_VERSION = 1
PROFILE = ""  # no MCAP profile (ros1/ros2 do not apply)

TOPIC_SAMPLE = "/ilc/sample"
TOPIC_EVENT = "/ilc/event"
TOPIC_PATH = "/ilc/path"  # waypoint missions: planned and flown position per position sample
TOPIC_SAMPLE_BLOCK = "/ilc/sample_block"  # /ilc/sample again, as binary rows (log.sample_block)
SCHEMA_SAMPLE = "solo_ilc.ControllerSample"
SCHEMA_EVENT = "solo_ilc.Event"
SCHEMA_PATH = "solo_ilc.PathSample"
SCHEMA_SAMPLE_BLOCK = "solo_ilc.SampleRows"
SCHEMA_RAW = "mavlink.frame"
RAW_ENCODING = "mavlink"  # message encoding of the raw-frame channels


def mavlink_topic(direction: Direction, msg_type: str) -> str:
    """Decoded MAVLink (JSON), one channel per message type, e.g. /mavlink/in/ATTITUDE."""
    return f"/mavlink/{direction}/{msg_type}"


def raw_topic(direction: Direction) -> str:
    """Every frame in that direction, as on the wire, in order: /mavlink/in/raw."""
    return f"/mavlink/{direction}/raw"


def mavlink_schema(msg_type: str) -> str:
    return f"mavlink.ardupilotmega.{msg_type}"


META_PASS = "solo_ilc.pass"
META_CONFIG = "solo_ilc.config"
META_MISSION = "solo_ilc.mission"
META_LEARNING = "solo_ilc.learning"
META_VEHICLE = "solo_ilc.vehicle"
META_OUTCOME = "solo_ilc.outcome"

ATTACH_FEEDFORWARD = "feedforward.npz"
ATTACH_REFERENCE = "reference.npz"
ATTACH_MISSION_PREFIX = "mission/"

EVENT_KINDS = frozenset(
    {
        "pass_start",
        "pass_stop",
        "mode_change",
        "armed",
        "disarmed",
        "abort",
        "warning",
        "info",
        "link_lost",
        "link_restored",
        "rate",
        "gap",
        "reset",
        "settled",
        "learning",
    }
)

# Foxglove's well-known schemas (JSON-encoded), beside the channels above: what its 3D, map
# and log panels show without any setup, the same in a pass log and live (``log.foxglove``).
TOPIC_TF = "/foxglove/tf"  # foxglove.FrameTransform: the vehicle in the map frame
TOPIC_PATH_PLANNED = "/foxglove/path/planned"  # foxglove.PosesInFrame, once per pass
TOPIC_PATH_FLOWN = "/foxglove/path/flown"  # foxglove.PosesInFrame, the track so far
TOPIC_FIX = "/foxglove/fix"  # foxglove.LocationFix, per GLOBAL_POSITION_INT
TOPIC_LOG = "/foxglove/log"  # foxglove.Log, per event
TOPIC_PASS = "/ilc/pass"  # live only: each pass's metrics at its end (fly --json's row)
SCHEMA_PASS = "solo_ilc.PassReport"
