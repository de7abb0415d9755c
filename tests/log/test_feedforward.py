"""The feedforward store: round trip, refusals naming the file and the array, atomic writes
that survive a crash at any moment."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
from killing import run_and_kill

from solo_ilc.control.reference import Reference
from solo_ilc.log import (
    Feedforward,
    FeedforwardError,
    latest_feedforward,
    load_feedforward,
    save_feedforward,
    write_feedforward,
)
from solo_ilc.log import atomic as atomic_module
from solo_ilc.log.feedforward import FORMAT
from solo_ilc.log.npz import npz_bytes

DIGEST = "ab" * 32


def reference(n: int = 50, dt: float = 0.02) -> Reference:
    return Reference(dt=dt, x1d=np.zeros((n + 2, 3)))


def learned(iteration: int, n: int = 50, dt: float = 0.02) -> Feedforward:
    rng = np.random.default_rng(iteration)
    s = rng.normal(size=(n, 3))
    s[-1] = np.nan  # the last sample has no successor: S unknown
    return Feedforward(
        iteration, dt, rng.normal(scale=0.01, size=(n, 3)), DIGEST, "cd" * 32,
        source_log=f"iter-{iteration - 1:04d}.mcap", S=s, meta={"yaw_anchor": 0.25},
    )  # fmt: skip


def test_round_trip_is_exact_and_the_bytes_deterministic(tmp_path: Path) -> None:
    ff = learned(3)
    path = save_feedforward(tmp_path, ff)
    assert path.name == "feedforward-0003.npz"
    back = load_feedforward(path, reference(), DIGEST, "cd" * 32)
    np.testing.assert_array_equal(back.u_ilc, ff.u_ilc)
    assert back.S is not None and ff.S is not None
    np.testing.assert_array_equal(back.S, ff.S)
    np.testing.assert_array_equal(back.t, np.arange(50) * 0.02)
    assert (back.iteration, back.dt, back.source_log, back.meta) == (
        3,
        0.02,
        ff.source_log,
        ff.meta,
    )
    assert path.read_bytes() == ff.to_bytes() == back.to_bytes()
    with np.load(path, allow_pickle=False) as z:  # plain numpy reads it too
        assert z["u_ilc"].shape == (50, 3) and str(z["format"]) == FORMAT


def test_zeros_for_the_first_pass() -> None:
    ff = Feedforward.zeros(reference(20), DIGEST)
    assert ff.iteration == 0 and ff.S is None
    np.testing.assert_array_equal(ff.u_ilc, np.zeros((20, 3)))


@pytest.mark.parametrize(
    ("kwargs", "key", "message"),
    [
        ({"reference": reference(n=49)}, "u_ilc", "has 50 samples, the run's reference has 49"),
        ({"reference": reference(dt=0.01)}, "dt", "is 0.02 s, the run's is 0.01 s"),
        ({"reference_sha256": "ef" * 32}, "reference_sha256", "was learned on reference abab"),
        ({"controller_sha256": "00" * 32}, "controller_sha256", "gains, model or learning"),
    ],
)
def test_a_feedforward_for_another_run_is_refused(
    tmp_path: Path, kwargs: dict[str, object], key: str, message: str
) -> None:
    path = save_feedforward(tmp_path, learned(1))
    with pytest.raises(FeedforwardError) as err:
        load_feedforward(path, **kwargs)  # type: ignore[arg-type]
    assert str(err.value).startswith(f"{path}: {key}: ")
    assert message in str(err.value)


def good_arrays() -> dict[str, np.ndarray]:
    return {
        "format": np.array(FORMAT),
        "iteration": np.array(1, dtype=np.int64),
        "dt": np.array(0.02),
        "t": np.arange(10) * 0.02,
        "u_ilc": np.zeros((10, 3)),
        "reference_sha256": np.array(DIGEST),
        "controller_sha256": np.array(""),
        "source_log": np.array(""),
        "meta_json": np.array("{}"),
    }


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"u_ilc": np.zeros((10, 2))}, "u_ilc", "must be (N, 3)"),
        ({"u_ilc": np.zeros((10, 3, 1))}, "u_ilc", "must be a 2-d array"),
        ({"u_ilc": np.zeros((10, 3), dtype=np.int64)}, "u_ilc", "of kind 'f'"),
        ({"u_ilc": np.full((10, 3), np.nan)}, "u_ilc", "non-finite"),
        ({"u_ilc": np.full((10, 3), np.inf)}, "u_ilc", "non-finite"),
        ({"S": np.full((10, 3), np.inf)}, "S", "no infinities"),
        ({"S": np.zeros((9, 3))}, "S", "must be (10, 3)"),
        ({"dt": np.array(-0.02)}, "dt", "must be positive"),
        ({"dt": np.array(np.nan)}, "dt", "must be positive"),
        ({"t": np.arange(10) * 0.01}, "t", "must be k * dt"),
        ({"t": np.arange(9) * 0.02}, "t", "must be k * dt"),
        ({"iteration": np.array(-1)}, "iteration", "must be >= 0"),
        ({"format": np.array("something else")}, "format", "expected 'solo-ilc feedforward v1'"),
        ({"meta_json": np.array("{not json")}, "meta_json", "not JSON"),
        ({"reference_sha256": None}, "reference_sha256", "array missing"),
        ({"path_accel": np.zeros((10, 2))}, "path_accel", "come together"),
        ({"path_accel": np.zeros((10, 3)), "path_climb": np.zeros(10)}, "path_accel", "(10, 2)"),
        ({"path_accel": np.zeros((10, 2)), "path_climb": np.zeros(9)}, "path_climb", "(10,)"),
        (
            {"path_accel": np.full((10, 2), np.nan), "path_climb": np.zeros(10)},
            "path_accel",
            "finite",
        ),
    ],
)
def test_a_malformed_file_is_refused_naming_the_array(
    tmp_path: Path, change: dict[str, np.ndarray | None], key: str, message: str
) -> None:
    arrays = good_arrays()
    for k, v in change.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    path = tmp_path / "feedforward-0001.npz"
    path.write_bytes(npz_bytes(arrays))
    with pytest.raises(FeedforwardError) as err:
        load_feedforward(path)
    assert str(err.value).startswith(f"{path}: {key}: "), str(err.value)
    assert message in str(err.value)


def test_not_an_npz_truncated_or_pickled_is_refused(tmp_path: Path) -> None:
    good = learned(1).to_bytes()
    cases = {
        "garbage.npz": b"definitely not a zip file",
        "cut.npz": good[: len(good) // 2],
        "empty.npz": b"",
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    np.savez(tmp_path / "pickled.npz", u_ilc=np.array([{"a": 1}], dtype=object))
    for name in [*cases, "pickled.npz"]:
        with pytest.raises(FeedforwardError, match=rf"{name}: not a readable \.npz"):
            load_feedforward(tmp_path / name)


def test_existing_files_are_never_replaced(tmp_path: Path) -> None:
    path = save_feedforward(tmp_path, learned(2))
    before = path.read_bytes()
    with pytest.raises(FileExistsError):
        save_feedforward(tmp_path, learned(2, n=60))
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["feedforward-0002.npz"]


def test_a_crash_between_write_and_rename_keeps_the_previous_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    save_feedforward(tmp_path, learned(1))
    over = write_feedforward(tmp_path / "current.npz", learned(1))
    before = over.read_bytes()

    def crash(src: str, dst: str) -> None:
        raise KeyboardInterrupt("power cut")

    monkeypatch.setattr(atomic_module.os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        save_feedforward(tmp_path, learned(2))
    with pytest.raises(KeyboardInterrupt):
        write_feedforward(over, learned(7), overwrite=True)
    monkeypatch.undo()
    assert over.read_bytes() == before
    found = latest_feedforward(tmp_path, reference(), DIGEST)
    assert found is not None and found[1].iteration == 1
    # A real crash leaves the temp file behind: it is ignored.
    torn = tmp_path / ".feedforward-0002.npz.x1y2.tmp"
    torn.write_bytes(learned(2).to_bytes()[:500])
    found = latest_feedforward(tmp_path)
    assert found is not None and found[0].name == "feedforward-0001.npz"


def test_latest_picks_the_highest_and_refuses_a_damaged_one(tmp_path: Path) -> None:
    assert latest_feedforward(tmp_path) is None
    for j in (0, 1, 2, 10):
        save_feedforward(tmp_path, learned(j) if j else Feedforward.zeros(reference(), DIGEST))
    found = latest_feedforward(tmp_path, reference(), DIGEST)
    assert found is not None and found[0].name == "feedforward-0010.npz"
    (tmp_path / "feedforward-0011.npz").write_bytes(learned(11).to_bytes()[:-40])
    with pytest.raises(FeedforwardError, match=r"feedforward-0011\.npz"):
        latest_feedforward(tmp_path)
    (tmp_path / "feedforward-0011.npz").unlink()
    (tmp_path / "feedforward-0012.npz").write_bytes(learned(5).to_bytes())
    with pytest.raises(FeedforwardError, match=r"iteration: is 5, the name says 12"):
        latest_feedforward(tmp_path)


WRITER = """
import sys
from pathlib import Path
import numpy as np
from solo_ilc.log import Feedforward, save_feedforward, write_feedforward
run = Path(sys.argv[1])
rng = np.random.default_rng(int(sys.argv[2]))
n = 100_000
print("ready", flush=True)
j = int(sys.argv[3])
while True:
    ff = Feedforward(j, 0.01, rng.normal(size=(n, 3)), "ab" * 32)
    save_feedforward(run, ff)
    write_feedforward(run / "current.npz", ff, overwrite=True)
    j += 1
"""


def test_kill_9_while_writing_never_leaves_a_half_file_that_loads(tmp_path: Path) -> None:
    rng = random.Random(7)
    start = 0
    for attempt in range(4):
        run_and_kill(WRITER, [str(tmp_path), str(attempt), str(start)], rng.uniform(0.05, 0.4))
        files = sorted(tmp_path.glob("feedforward-*.npz"))
        for p in files:
            ff = load_feedforward(p)  # every file under the final name is whole
            assert ff.n == 100_000 and p.name == f"feedforward-{ff.iteration:04d}.npz"
        if (tmp_path / "current.npz").exists():
            load_feedforward(tmp_path / "current.npz")
        found = latest_feedforward(tmp_path)
        if found is not None:
            start = found[1].iteration + 1
    temps = [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    print(f"{start} files written across 4 kills, {len(temps)} torn temp files left and ignored")
    assert start > 0


def test_a_path_correction_travels_with_the_attitude_term_in_one_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    base = learned(2)
    accel, climb = rng.normal(size=(50, 2)), rng.normal(size=50)
    ff = Feedforward(
        base.iteration, base.dt, base.u_ilc, DIGEST, "cd" * 32, S=base.S,
        path_accel=accel, path_climb=climb,
    )  # fmt: skip
    back = load_feedforward(save_feedforward(tmp_path, ff), reference(), DIGEST)
    assert back.path_accel is not None and back.path_climb is not None
    np.testing.assert_array_equal(back.path_accel, accel)
    np.testing.assert_array_equal(back.path_climb, climb)
    assert learned(1).path_accel is None  # a run that does not learn its path: none
