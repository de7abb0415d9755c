"""Where a third-party flight was, as its log says, and the same in metres from a mission's
home (the flat earth of ``solo_ilc.mission.route``, as ArduPilot's Location does it).

The readers keep the samples as logged: latitude and longitude (degrees) with an altitude
(above mean sea level, or above the vehicle's home), or north/east/down metres from the
EKF origin where the log has only a local position. The mission's home is known only at
replay, so the conversion to metres happens there (``ned_from``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from solo_ilc.mission import GeoPoint
from solo_ilc.mission.route import M_PER_DEG
from solo_ilc.replay.series import Series

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
# geodetic: (lat deg, lon deg, altitude m up) with the altitude above ``amsl`` sea level or
# above the vehicle's ``home``; local: (north, east, down) m from the EKF ``origin``
Altitude = Literal["amsl", "home", "origin"]


@dataclass(frozen=True)
class LoggedPosition:
    """A position stream and how to read its values: ``altitude`` says the frame (see
    ``Altitude``); ``source`` which message and fields fed it, and why that one."""

    series: Series
    altitude: Altitude
    source: str

    def ned_from(self, home: GeoPoint) -> Series:
        """The samples as north/east/down metres from ``home``. A local position is taken
        as it is: the EKF origin is where the vehicle first had a fix, which is its home
        unless it was set elsewhere (the output says so)."""
        s = self.series
        if self.altitude == "origin":
            return s
        lat, lon, up = s.v[:, 0], s.v[:, 1], s.v[:, 2]
        north = (lat - home.lat) * M_PER_DEG
        east = (lon - home.lon) * M_PER_DEG * math.cos(math.radians(home.lat))
        down = -(up - home.alt_amsl) if self.altitude == "amsl" else -up
        return replace(s, v=np.column_stack((north, east, down)))


def has_fix(lat: FloatArray, lon: FloatArray) -> BoolArray:
    """Samples that are a place: ArduPilot sends 0, 0 before it has a position, and a
    damaged record can hold anything."""
    ok: BoolArray = (np.abs(lat) <= 90.0) & (np.abs(lon) <= 180.0) & ((lat != 0.0) | (lon != 0.0))
    return ok
