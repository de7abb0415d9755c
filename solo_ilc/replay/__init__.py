"""Replaying logged flights into the next feedforward (``solo-ilc replay``).

- ``replay_logs(paths, options=, config_path=, mission_path=, feedforward_path=)`` ->
  ``ReplayResult`` (``feedforward``: u_ilc_{j+1} in the store's format; ``passes``;
  ``read``; ``as_json()``): our MCAP logs of one run, or one .bin/.tlog flight;
- ``replay_mcap(paths, partial=)``, ``mcap_trace(log)``: our own logs;
- ``read_dataflash(path)``, ``read_tlog(path)`` -> ``FlightLog``; ``replay_flight``;
- ``PassTrace``: one pass on its grid, what the report plots;
- ``ReplayError``: a refusal naming the file, with what was readable.

The rules are stated where they are implemented: ``segments`` (a log's clocks: reboots,
a circular log's wrap), ``series`` (cleaning, resampling, gaps), ``window``,
``loop_model`` (which model), ``param_model`` (ArduCopter's cascade from the log's
parameters), ``flight_replay`` (the pass grid), ``listing`` (``--list``) and
``mcap_replay``.
"""

from solo_ilc.replay.errors import ReplayError
from solo_ilc.replay.flight_replay import FlightOptions, replay_flight
from solo_ilc.replay.inputs import read_flight, replay_logs
from solo_ilc.replay.mcap_replay import mcap_trace, replay_mcap
from solo_ilc.replay.result import ReplayResult
from solo_ilc.replay.trace import PassTrace

__all__ = [
    "FlightOptions",
    "PassTrace",
    "ReplayError",
    "ReplayResult",
    "mcap_trace",
    "read_flight",
    "replay_flight",
    "replay_logs",
    "replay_mcap",
]
