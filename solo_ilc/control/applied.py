"""When each target reached the vehicle, and what the vehicle had at each sample.

A late link moves a pass's targets: target k (computed from sample k) reaches the vehicle
``delay[k]`` samples after sample k (measured per target: ``Vehicle.send_attitude_target``'s probe).
The update of eq. (60) learns u(k) from S(k + lead); with the target applied
``delay[k]`` late, what u(k) did shows in S only from k + delay[k] on, so it learns from
S(k + lead + delay[k]) (``learning.learning_update``'s ``delay``). The loop fit
(``identification``) fits the inputs the vehicle held (``applied_inputs``), not the ones
sent. Pure numpy, like the rest of the control core.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def delay_samples(applied_ms: FloatArray, valid: BoolArray, dt: float) -> IntArray:
    """(n,) whole samples each target reached the vehicle after its sample: measured where
    the vehicle answered, interpolated between (an answer lost on the link), 0 everywhere
    when nothing was measured (a vehicle that does not answer TIMESYNC, an older log)."""
    d = np.asarray(applied_ms, dtype=np.float64)
    ok = np.isfinite(d) & np.asarray(valid, dtype=np.bool_)
    n = d.shape[0]
    if not ok.any():
        return np.zeros(n, np.int64)
    k = np.arange(n)
    filled = np.interp(k, k[ok], d[ok])
    return np.maximum(0, np.rint(filled / (dt * 1000.0))).astype(np.int64)


def applied_inputs(
    u_hat: FloatArray, valid: BoolArray, delay: IntArray
) -> tuple[FloatArray, BoolArray]:
    """(u the vehicle held at each sample m, where it held one): the target that arrived
    last by m (arrival k + delay[k]; of two arriving together, the later sample's)."""
    n = u_hat.shape[0]
    k = np.flatnonzero(valid)
    arrival = k + delay[k]
    order = np.lexsort((k, arrival))
    k, arrival = k[order], arrival[order]
    last = np.searchsorted(arrival, np.arange(n), side="right") - 1
    held = last >= 0
    out = np.zeros_like(u_hat)
    out[held] = u_hat[k[last[held]]]
    return out, held


def learning_offsets(ahead: IntArray, delay: IntArray, valid: BoolArray) -> IntArray:
    """(n,) per index i of u_ilc: samples past i at which u_ilc(i) reached the vehicle.
    Sample k flew index i = k + ahead[k] (clamped to the pass) and its target arrived at
    k + delay[k]: the offset is their difference, negative when it came early; an index
    no sample flew takes its neighbours'; of two samples flying one index, the later's
    (it replaced the first). All zero without measured delays."""
    n = ahead.shape[0]
    k = np.flatnonzero(valid)
    if k.size == 0:
        return np.zeros(n, np.int64)
    i = np.minimum(k + ahead[k], n - 1)
    arrival = k + delay[k]
    off = np.zeros(n, np.float64)
    seen = np.zeros(n, np.bool_)
    off[i] = arrival - i  # later k overwrite earlier ones at the same i
    # The pass's first targets, when they reach the vehicle together with a later one (a
    # lockstep vehicle that ran on while the service got its first answer out: delays 3, 2,
    # 1, 0), never acted: the vehicle held the last of them. What they did shows nowhere, so
    # they learn as if on time; given the later sample's offset, all of them learned its one
    # error again (the first samples' term 3x the middle's under sensor noise).
    first = arrival == arrival.min()
    first[np.flatnonzero(first)[-1]] = False
    off[i[first]] = 0.0
    seen[i] = True
    idx = np.arange(n)
    filled = np.interp(idx, idx[seen], off[seen])
    return np.rint(filled).astype(np.int64)
