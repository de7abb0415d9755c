"""The Foxglove scene's geometry (solo_ilc.log.foxglove): NED positions and Euler angles
to the ENU map and FLU body, checked against rotation matrices built independently."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from solo_ilc.log import foxglove

NED_TO_ENU = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
FRD_TO_FLU = np.diag([1.0, -1, -1])


def _ned_frd(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _matrix(q: dict[str, float]) -> np.ndarray:
    w, x, y, z = q["w"], q["x"], q["y"], q["z"]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


angle = st.floats(-1.4, 1.4)


@given(angle, angle, st.floats(-math.pi, math.pi))
def test_the_vehicle_rotation_is_the_ned_attitude_seen_in_enu(
    roll: float, pitch: float, yaw: float
) -> None:
    expected = NED_TO_ENU @ _ned_frd(roll, pitch, yaw) @ FRD_TO_FLU
    got = _matrix(foxglove.vehicle_rotation(roll, pitch, yaw))
    np.testing.assert_allclose(got, expected, atol=1e-12)


@pytest.mark.parametrize(
    ("attitude", "nose"),
    [
        ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),  # heading north: the map's +y
        ((0.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0)),  # east: +x
        ((0.0, math.radians(30), 0.0), (0.0, math.cos(math.radians(30)), 0.5)),  # nose up
    ],
)
def test_the_nose_points_where_the_heading_says(
    attitude: tuple[float, float, float], nose: tuple[float, float, float]
) -> None:
    r = _matrix(foxglove.vehicle_rotation(*attitude))
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], nose, atol=1e-12)


def test_positions_go_from_ned_to_enu_and_stamps_split_exactly() -> None:
    tf = foxglove.frame_transform(12.000000001, (0.0, 0.0, 0.0), (3.0, -4.0, -10.0))
    assert tf["translation"] == {"x": -4.0, "y": 3.0, "z": 10.0}  # 10 m up
    assert tf["timestamp"] == {"sec": 12, "nsec": 1}
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("map", "vehicle")
    path = foxglove.poses_in_frame(0.0, [(1.0, 2.0, -3.0)])
    assert path["poses"][0]["position"] == {"x": 2.0, "y": 1.0, "z": 3.0}
