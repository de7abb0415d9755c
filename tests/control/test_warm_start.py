"""A learned term carried from one loop to another: the receiving loop, given the mapped
term, produces what the source loop produced with its own (simulated here in the time
domain, independently of the frequency-domain mapping)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from solo_ilc.control.inner_model import PaperCascadeModel, SecondOrderLoopModel
from solo_ilc.control.learning import zero_phase_lowpass
from solo_ilc.control.pid import PidGains
from solo_ilc.control.warm_start import WarmStartError, attitude_response, map_term

DT = 0.01


def _term(n: int) -> np.ndarray:
    t = np.arange(n) * DT
    fade = np.clip(t / 2.0, 0, 1) * np.clip((t[-1] - t) / 2.0, 0, 1)
    return (0.02 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 0.9 * t + 1)) * fade


def _second_order_output(u: np.ndarray, wn: float, zeta: float) -> np.ndarray:
    sys = signal.lti([wn * wn], [1.0, 2 * zeta * wn, wn * wn])
    t = np.arange(len(u)) * DT
    return np.asarray(signal.lsim(sys, u, t)[1])


def test_the_receiving_loop_flies_the_mapped_term_as_the_source_flew_its_own() -> None:
    a = SecondOrderLoopModel((9.5, 7.5, 5.2), (1.16, 0.91, 0.54))
    b = SecondOrderLoopModel((6.0, 5.0, 4.0), (0.8, 0.7, 0.5))
    u_a = np.column_stack([_term(3000)] * 3)
    u_b = map_term(
        u_a, DT, [attitude_response(a, i) for i in range(3)],
        [attitude_response(b, i) for i in range(3)], [None, None, None],
    )  # fmt: skip
    for i in range(3):
        y_a = _second_order_output(u_a[:, i], a.wn[i], a.zeta[i])
        y_b = _second_order_output(u_b[:, i], b.wn[i], b.zeta[i])
        copied = _second_order_output(u_a[:, i], b.wn[i], b.zeta[i])
        err_mapped = np.sqrt(np.mean((y_b - y_a) ** 2))
        err_copied = np.sqrt(np.mean((copied - y_a) ** 2))
        assert err_mapped < 0.02 * np.sqrt(np.mean(y_a**2)), i
        assert err_mapped < 0.05 * err_copied, i  # mapping, not copying, is what works


def test_identical_loops_give_the_term_back_through_the_q_filter_only() -> None:
    m = SecondOrderLoopModel((9.0, 9.0, 9.0), (1.0, 1.0, 1.0))
    u = np.column_stack([_term(2000)] * 3)
    same = map_term(u, DT, [attitude_response(m, i) for i in range(3)],
                    [attitude_response(m, i) for i in range(3)], [None] * 3)  # fmt: skip
    np.testing.assert_allclose(same, u, atol=1e-12)
    q = map_term(u, DT, [attitude_response(m, i) for i in range(3)],
                 [attitude_response(m, i) for i in range(3)], [2.0] * 3)  # fmt: skip
    ref = zero_phase_lowpass(u, 2.0, DT)
    assert np.max(np.abs(q - ref)) < 0.02 * np.max(np.abs(u))


def test_the_papers_pid_loop_is_a_model_to_map_through_and_passes_dc() -> None:
    m = PaperCascadeModel(PidGains((5.0,) * 3, (1.0,) * 3, (1.5,) * 3), (0.01, 0.01, 0.02), DT)
    w = np.array([1e-4, 1.0, 10.0])
    t = attitude_response(m, 0)(w)
    assert abs(t[0] - 1.0) < 1e-3 and np.all(np.isfinite(t))


def test_a_term_that_is_not_finite_is_refused() -> None:
    m = SecondOrderLoopModel((9.0,) * 3, (1.0,) * 3)
    u = np.zeros((100, 3))
    u[5, 1] = np.nan
    r = [attitude_response(m, i) for i in range(3)]
    with pytest.raises(WarmStartError, match="not finite"):
        map_term(u, DT, r, r, [None] * 3)
