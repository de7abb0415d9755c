"""Iteration logs (one MCAP file per pass) and the feedforward store.

- ``iteration_writer``: ``IterationLogWriter``, ``PassHeader``, ``log_path``;
- ``iteration_reader``: ``read_iteration_log`` -> ``IterationLog``, ``parse_raw_frames``;
- ``indexed_reader``: ``read_selected`` (only the channels and sample fields a
  ``Selection`` names, through the summary's indexes when the file is whole);
- ``feedforward``: ``Feedforward``, ``save_feedforward``, ``load_feedforward``,
  ``latest_feedforward``;
- ``learning_record``: ``controller_digest`` and the learner <-> JSON mapping;
- ``names``: every topic, schema, metadata and attachment name.

The formats are documented in docs/formats.md.
"""

from solo_ilc.log.feedforward import (
    Feedforward,
    FeedforwardError,
    feedforward_path,
    latest_feedforward,
    load_feedforward,
    save_feedforward,
    write_feedforward,
)
from solo_ilc.log.indexed_reader import read_selected
from solo_ilc.log.iteration_reader import (
    CorruptLogError,
    IncompleteLogError,
    IterationLog,
    Selection,
    parse_raw_frames,
    read_iteration_log,
)
from solo_ilc.log.iteration_writer import IterationLogWriter, PassHeader, log_path
from solo_ilc.log.learning_record import controller_digest

__all__ = [
    "CorruptLogError",
    "Feedforward",
    "FeedforwardError",
    "IncompleteLogError",
    "IterationLog",
    "IterationLogWriter",
    "PassHeader",
    "Selection",
    "controller_digest",
    "feedforward_path",
    "latest_feedforward",
    "load_feedforward",
    "log_path",
    "parse_raw_frames",
    "read_iteration_log",
    "read_selected",
    "save_feedforward",
    "write_feedforward",
]
