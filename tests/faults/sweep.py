"""How tracking (ITAE) and the learned term degrade with link faults: the README's demo
(``missions/solo-sine.yaml`` on the paper's section 5.2 world, the paper's PID (53) inner
loop, lambda 0.5) flown for several passes over a clean link, 5, 10 and 20 % loss both
ways, and 0-50 ms jitter; prints markdown tables for docs/robustness.md.

    .venv/bin/python tests/faults/sweep.py [--passes 6] [--jobs 2] [--seed 0] [--out DIR]

Every case is a real ``solo-ilc fly`` (the bundled simulator in lockstep, its fault
injection seeded) with the same config: more attempts per parameter read and command (a
poor link needs them in preflight) and the divergence stop moved out of the way
(``fly.divergence_ratio`` 1000), so every pass is flown and learned from; the table marks
where the default stop (1.5x the first pass) would have ended the run. The faults hit
every message but the pass markers (NAMED_VALUE_INT ILC_PASS): they are the simulator's
scenario clock, which a real vehicle does not have; a lost one would leave that pass
without the section 5.2 disturbance (and the PID memory uncleared), a different world.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pymavlink.dialects.v20 import ardupilotmega

REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "missions" / "solo-sine.yaml"
WORLD = REPO / "config" / "scenarios" / "paper-5.2.yaml"
LAMBDA = 0.5  # the demo's
DEFAULT_DIVERGENCE = 1.5
WIFI_LATENCY = {"min_ms": 5.0, "max_ms": 40.0, "change_s": 0.2, "burst_pct": 2.0, "burst_ms": 30.0}
CASES: dict[str, dict[str, Any]] = {
    "clean": {},
    "loss 5 %": {"drop_pct": 5.0},
    "loss 10 %": {"drop_pct": 10.0},
    "loss 20 %": {"drop_pct": 20.0},
    "jitter 0-50 ms": {"jitter_ms": 50.0},
    # config/scenarios/solo-wifi.yaml's link: in order, 5-40 ms wandering, stalls, 1 % loss
    "wifi 5-40 ms": {"drop_pct": 1.0, "latency": WIFI_LATENCY},
}


def _setup(out: Path) -> Path:
    cfg = yaml.safe_load((REPO / "config" / "solo.yaml").read_text())
    cfg["link"] |= {"param_attempts": 10, "command_attempts": 10, "heartbeat_timeout_s": 6.0}
    cfg["fly"] |= {"divergence_ratio": 1000.0}
    path = out / "solo.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    world = yaml.safe_load(WORLD.read_text())
    every = sorted({m.msgname for m in ardupilotmega.mavlink_map.values()})
    link_messages = [n for n in every if n != "NAMED_VALUE_INT"]
    for name, faults in CASES.items():
        hit = dict(faults, messages=link_messages) if faults else {}
        doc = dict(world, description=f"paper-5.2 with {name}", faults=hit)
        (out / f"{_slug(name)}.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _slug(name: str) -> str:
    return name.replace(" ", "-").replace("%", "pct")


def _fly(out: Path, config: Path, name: str, passes: int, seed: int) -> dict[str, Any]:
    run = out / _slug(name)
    cmd = [
        sys.executable, "-m", "solo_ilc.cli", "fly", "--no-progress", "--no-plot", "--json",
        "--config", str(config), "--scenario", str(out / f"{_slug(name)}.yaml"),
        "--inner-loop", "paper", "--lambda", str(LAMBDA), "--seed", str(seed),
        "--mission", str(MISSION), "--iterations", str(passes), "--run", str(run),
    ]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, check=False)
    if done.returncode not in (0, 1):
        raise SystemExit(f"{name}: fly exited {done.returncode}: {done.stderr[-2000:]}")
    doc: dict[str, Any] = json.loads(done.stdout)
    doc["run_dir"] = run
    return doc


def _u_ilc(run: Path, j: int) -> np.ndarray[Any, Any] | None:
    from solo_ilc.log import feedforward_path, load_feedforward  # noqa: PLC0415

    path = feedforward_path(run, j)
    return load_feedforward(path).u_ilc if path.exists() else None


def _scaled_itae(p: dict[str, Any]) -> float:
    """Total ITAE over the samples flown, scaled to the pass's grid: ITAE sums only the
    samples there are, and a lost sample is not an accurate one."""
    grid = int(p["samples"]) + int(p["missing"])
    if not int(p["samples"]):
        return float("nan")  # completed with nothing flown: every sample came too late
    return float(sum(p["itae"].values())) * grid / int(p["samples"])


def _table(results: dict[str, dict[str, Any]], passes: int) -> str:
    lines = ["| pass | " + " | ".join(results) + " |", "|---" * (len(results) + 1) + "|"]
    for j in range(passes):
        cells = []
        for doc in results.values():
            tried = [p for p in doc["passes"] if p["iteration"] == j]
            done = [p for p in tried if p["outcome"] == "completed"]
            if not done:
                cells.append("-")
                continue
            p, first = done[0], doc["passes"][0]
            total = _scaled_itae(p)
            stop = " (stop)" if j > 0 and total > DEFAULT_DIVERGENCE * _scaled_itae(first) else ""
            lost = 100.0 * p["missing"] / (p["samples"] + p["missing"])
            again = f", {len(tried) - 1} aborted" if len(tried) > 1 else ""
            cells.append(f"{total:.3g} ({lost:.0f} % lost{again}){stop}")
        lines.append(f"| {j} | " + " | ".join(cells) + " |")
    gains = []
    for doc in results.values():
        done = [p for p in doc["passes"] if p["outcome"] == "completed"]
        gain = _scaled_itae(done[0]) / _scaled_itae(done[-1]) if len(done) > 1 else 1.0
        gains.append(f"{gain:.3g}x")
    lines.append("| first/last | " + " | ".join(gains) + " |")
    aborted = [
        f"- {name}: pass {p['iteration']} attempt {p['attempt']}: {p['kind']}: {p['reason']}"
        for name, doc in results.items()
        for p in doc["passes"]
        if p["outcome"] != "completed"
    ]
    return "\n".join([*lines, "", *aborted])


def _ff_table(results: dict[str, dict[str, Any]], passes: int) -> str:
    clean = results["clean"]["run_dir"]
    names = [n for n in results if n != "clean"]
    lines = [
        "| u_ilc for pass | ||clean|| rms deg | " + " | ".join(names) + " |",
        "|---" * (len(names) + 2) + "|",
    ]
    for j in range(1, passes + 1):
        ref = _u_ilc(clean, j)
        if ref is None:
            continue
        ref_rms = float(np.degrees(np.sqrt(np.mean(ref**2))))
        cells = []
        for n in names:
            u = _u_ilc(results[n]["run_dir"], j)
            if u is None:
                cells.append("-")
                continue
            d = float(np.degrees(np.sqrt(np.mean((u - ref) ** 2))))
            cells.append(f"{d:.3g} ({100.0 * d / ref_rms:.0f} %)")
        lines.append(f"| {j} | {ref_rms:.3g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--passes", type=int, default=6)
    ap.add_argument("--jobs", type=int, default=2, help="runs flown at once")
    ap.add_argument("--seed", type=int, default=0, help="the simulator's fault seed")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here")
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    args = ap.parse_args(argv)
    cases = [c.strip() for c in args.cases.split(",")]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        ap.error(f"unknown case(s) {unknown}; known: {list(CASES)}")
    out = args.out or Path(tempfile.mkdtemp(prefix="solo-ilc-sweep-"))
    out.mkdir(parents=True, exist_ok=True)
    config = _setup(out)
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = {n: pool.submit(_fly, out, config, n, args.passes, args.seed) for n in cases}
        results = {n: f.result() for n, f in futures.items()}
    print(
        f"ITAE deg s^2 (roll + pitch + yaw) per pass, samples lost; {MISSION.name} on "
        f"paper-5.2, paper inner loop, lambda {LAMBDA:g}, seed {args.seed}; (stop): the "
        f"default divergence stop ({DEFAULT_DIVERGENCE:g}x pass 0) would end the run here\n"
    )
    print(_table(results, args.passes))
    print(
        "\nRMS over samples and axes of u_ilc(case) - u_ilc(clean), deg (and relative to "
        "the clean term), for the feedforward learned after each pass\n"
    )
    if "clean" in results:
        print(_ff_table(results, args.passes))
    print(f"\nruns: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
