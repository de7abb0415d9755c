"""When targets reached the vehicle (control.applied) and the update learning from there."""

from __future__ import annotations

import numpy as np

from solo_ilc.control.applied import applied_inputs, delay_samples, learning_offsets
from solo_ilc.control.learning import learning_update


def test_delays_are_whole_samples_measured_or_interpolated_and_zero_unmeasured() -> None:
    valid = np.ones(6, np.bool_)
    ms = np.array([0.0, 14.0, np.nan, np.nan, 41.0, np.nan])
    np.testing.assert_array_equal(delay_samples(ms, valid, 0.01), [0, 1, 2, 3, 4, 4])
    nothing = np.full(6, np.nan)
    np.testing.assert_array_equal(delay_samples(nothing, valid, 0.01), np.zeros(6))


def test_the_vehicle_holds_the_target_that_arrived_last() -> None:
    u = np.arange(6, dtype=np.float64)[:, None] * np.ones((1, 3))
    valid = np.array([True, True, True, False, True, True])
    # 0 arrives at 2, 1 at 2 (replacing it), 2 at 4, 4 overtakes nothing and lands at 4 too
    delay = np.array([2, 1, 2, 0, 0, 0])
    held_u, held = applied_inputs(u, valid, delay)
    np.testing.assert_array_equal(held, [False, False, True, True, True, True])
    np.testing.assert_array_equal(held_u[:, 0], [0, 0, 1, 1, 4, 5])


def test_offsets_say_where_each_index_arrived_and_shift_the_update_there() -> None:
    n = 8
    valid = np.ones(n, np.bool_)
    ahead = np.full(n, 2)
    delay = np.array([2, 2, 3, 3, 2, 1, 2, 2])
    off = learning_offsets(ahead, delay, valid)
    # index i = k + 2 arrived at k + delay[k]: offset delay[k] - 2; samples 5, 6 and 7 all
    # fly index 7 (clamped), and the last of them, arriving at 9, is the one it keeps
    np.testing.assert_array_equal(off[2:], [0, 0, 1, 1, 0, 2])
    np.testing.assert_array_equal(off[:2], [0, 0])  # no sample flew them: the neighbour's
    S = np.zeros((n, 3))
    S[5, 0] = 1.0
    shifted = learning_update(np.zeros((n, 3)), S, (1.0, 1.0, 1.0), 1.0, delay=off)
    # u(k) learns from S(k + off(k)): only the index whose target arrived at 5 learns
    assert shifted[:, 0].nonzero()[0].tolist() == [k for k in range(n) if k + off[k] == 5]
    plain = learning_update(np.zeros((n, 3)), S, (1.0, 1.0, 1.0), 1.0)
    np.testing.assert_array_equal(
        learning_update(np.zeros((n, 3)), S, (1.0, 1.0, 1.0), 1.0, delay=np.zeros(n, np.int64)),
        plain,
    )


def test_first_targets_that_arrive_together_never_acted_and_learn_as_if_on_time() -> None:
    """A lockstep vehicle that ran on while the first answer got out: targets 0-3 all
    reach it at sample 3, it holds target 3; 0-2 did nothing, and learn from their own
    samples, not all from sample 3's error."""
    n = 8
    valid = np.ones(n, np.bool_)
    off = learning_offsets(np.zeros(n, np.int64), np.array([3, 2, 1, 0, 0, 1, 0, 0]), valid)
    np.testing.assert_array_equal(off, [0, 0, 0, 0, 0, 1, 0, 0])
    S = np.zeros((n, 3))
    S[3, 0] = 1.0
    u = learning_update(np.zeros((n, 3)), S, (1.0, 1.0, 1.0), 1.0, delay=off)
    assert u[:, 0].nonzero()[0].tolist() == [3]  # sample 3's error is learned once
