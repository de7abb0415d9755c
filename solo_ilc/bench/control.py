"""Bench section ``control``: the control core's hot paths.

- the per-sample ILSMC law for 3 axes (plain-float ``IlsmcLaw.step`` against the numpy
  variant, same inputs, same run; target median < 20 us in CPython);
- the between-pass update (``IlsmcLearner.next_feedforward``: S from the states, then
  eq. (60)) for N = 2,000 and 200,000 samples (targets 0.2 ms and 20 ms);
- one full 20 s simulated pass of plant + PID + ILSMC (no target: it sets how long the
  paper reproduction takes);
- iterations to converge: passes until the ITAE (all axes) is 10x and 100x below the
  first pass's, on the paper's section 5.2 experiment, beside PD-ILC's in the same run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Protocol

import numpy as np

from solo_ilc.bench.numpy_law import NumpyIlsmcLaw
from solo_ilc.bench.registry import (
    BenchOptions,
    BenchRow,
    median,
    percentile,
    register,
    time_repeated,
)
from solo_ilc.config import load_config
from solo_ilc.control.closed_loop import simulate_pass
from solo_ilc.control.ilsmc import IlsmcGains
from solo_ilc.control.inner_model import PaperCascadeModel
from solo_ilc.control.iteration import IlsmcLearner
from solo_ilc.control.pid import PidGains
from solo_ilc.control.reference import Reference
from solo_ilc.paper.controllers import build
from solo_ilc.paper.experiments import fly
from solo_ilc.paper.scenarios import PaperSettings, reference_62, tracking

SECTION = "control"


class _Law(Protocol):
    def step(self, k: int, x1: Vec3, x2: Vec3) -> object: ...


Vec3 = tuple[float, float, float]
US = 1e6
MS = 1e3


def _per_sample(opts: BenchOptions) -> list[BenchRow]:
    cfg = load_config()
    sc = tracking(cfg, PaperSettings(dt=cfg.controller.dt))
    ctrl = build("ILSMC", sc, cfg)
    log = simulate_pass(sc.setup, ctrl)  # realistic states, and a learned u_ilc
    learner = ctrl.learner  # type: ignore[attr-defined]
    x1 = [tuple(r) for r in log.x1.tolist()]
    x2 = [tuple(r) for r in log.x2.tolist()]
    n = len(x1)
    model = learner.model
    assert isinstance(model, PaperCascadeModel)

    plain = learner.law()
    vec = NumpyIlsmcLaw(learner.gains, model, sc.reference, learner.u_ilc)
    for k in range(n):  # same targets before anything is timed
        a = plain.step(k, x1[k], x2[k]).u_hat
        b = vec.step(k, x1[k], x2[k])[0]
        if not np.allclose(a, b, rtol=1e-12, atol=1e-12):
            raise AssertionError(f"numpy law differs from IlsmcLaw at sample {k}: {a} vs {b}")

    def sweep(make_law: Callable[[], _Law], passes: int) -> list[float]:
        out: list[float] = []
        clock = time.perf_counter_ns
        for _ in range(passes):
            law = make_law()
            step = law.step
            for k in range(n):
                xa, xb = x1[k], x2[k]
                t0 = clock()
                step(k, xa, xb)
                out.append((clock() - t0) * 1e-9)
        return out

    passes = opts.reps(5, 1)
    t_plain = sweep(learner.law, passes)
    t_vec = sweep(lambda: NumpyIlsmcLaw(learner.gains, model, sc.reference, learner.u_ilc), passes)
    pm, vm = median(t_plain) * US, median(t_vec) * US
    return [
        BenchRow(SECTION, "ILSMC law per sample, plain floats (median)", pm, "us", target=20.0),
        BenchRow(
            SECTION, "ILSMC law per sample, plain floats (p99)", percentile(t_plain, 99) * US, "us"
        ),
        BenchRow(
            SECTION,
            "ILSMC law per sample, numpy 3-vectors (median)",
            vm,
            "us",
            baseline=pm,
            baseline_name="plain floats",
            note="the alternative measured; the law ships in plain floats",
        ),
        BenchRow(
            SECTION, "ILSMC law per sample, numpy 3-vectors (p99)", percentile(t_vec, 99) * US, "us"
        ),
    ]


def _update(opts: BenchOptions) -> list[BenchRow]:
    cfg = load_config()
    c = cfg.controller
    rows = []
    rng = np.random.default_rng(0)
    for n, target in ((2_000, 0.2), (200_000, 20.0)):
        ref = Reference.from_function(reference_62, n * c.dt, c.dt)
        pid = PidGains(cfg.inner_loop.kp, cfg.inner_loop.ki, cfg.inner_loop.kd)
        model = PaperCascadeModel(pid, cfg.inertia_estimate, c.dt)
        learner = IlsmcLearner(IlsmcGains(c.c, c.mu, c.lam), model, ref, u_ilc_limit=c.u_ilc_limit)
        x1 = ref.x1d[:n] + rng.normal(0, 0.01, (n, 3))
        x2 = ref.x2d[:n] + rng.normal(0, 0.1, (n, 3))
        reps = opts.reps(50 if n <= 2_000 else 10, 3)
        samples = time_repeated(partial(learner.next_feedforward, x1, x2), reps)
        rows.append(
            BenchRow(
                SECTION,
                f"between-pass update N={n:,} (median)",
                median(samples) * MS,
                "ms",
                target=target,
                note="S from states + eq. (60)",
            )
        )
    return rows


def _full_pass(opts: BenchOptions) -> list[BenchRow]:
    cfg = load_config()
    sc = tracking(cfg, PaperSettings(dt=cfg.controller.dt))
    ctrl = build("ILSMC", sc, cfg)
    samples = time_repeated(lambda: simulate_pass(sc.setup, ctrl), opts.reps(5, 1))
    return [
        BenchRow(
            SECTION,
            f"full 20 s simulated pass, {sc.reference.n} samples (median)",
            median(samples) * MS,
            "ms",
            note="plant + PID + ILSMC + learning",
        )
    ]


def _passes_to(itae: list[float], factor: float) -> int | None:
    """The first pass at or below the first pass's ITAE / ``factor`` (None: none)."""
    return next((j for j, v in enumerate(itae) if v <= itae[0] / factor), None)


def _convergence(opts: BenchOptions) -> list[BenchRow]:
    cfg = load_config()
    settings = PaperSettings(dt=cfg.controller.dt)
    sc = tracking(cfg, settings)
    itae = {
        name: [
            sum(p.values()) for p in fly(sc, build(name, sc, cfg), settings.passes).itae_per_pass()
        ]
        for name in ("ILSMC", "PD-ILC")
    }
    rows = []
    for factor in (10.0, 100.0):
        ours, theirs = _passes_to(itae["ILSMC"], factor), _passes_to(itae["PD-ILC"], factor)
        # not reached: the passes flown, and the note says so (JSON has no infinity)
        never = f"; not reached in {settings.passes} passes" if ours is None else ""
        rows.append(
            BenchRow(
                SECTION,
                f"passes to {factor:g}x lower ITAE, section 5.2 (ILSMC)",
                float(settings.passes if ours is None else ours),
                "passes",
                baseline=None if theirs is None else float(theirs),
                baseline_name="PD-ILC",
                note=f"lambda {cfg.controller.lam:g}; pass 0 unlearned{never}",
            )
        )
    return rows


@register(SECTION)
def control_section(opts: BenchOptions) -> list[BenchRow]:
    return _per_sample(opts) + _update(opts) + _full_pass(opts) + _convergence(opts)
