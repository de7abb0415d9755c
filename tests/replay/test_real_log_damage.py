"""200 damaged copies of each real log (seeded: cut short, bits flipped, a block
overwritten) through ``solo-ilc replay``: a result, or a refusal (exit 2, one line naming
the file), never a traceback; ``--list`` on a tenth of them the same."""

from __future__ import annotations

import random
from collections import Counter
from pathlib import Path

import pytest
from shared_logs import BIN, TLOG, shared_log

from solo_ilc.cli import main

COPIES = 200
# a short window inside each log's flight, so the 400 replays stay quick
WINDOWS = {BIN: ["--window", "100:110"], TLOG: ["--segment", "1", "--window", "45:55"]}


def damaged(data: bytes, i: int) -> tuple[str, bytes]:
    rng = random.Random(i)
    how = ("cut", "bits", "block")[i % 3]
    if how == "cut":
        return how, data[: rng.randrange(len(data))]
    b = bytearray(data)
    if how == "bits":
        for _ in range(rng.randrange(1, 64)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
    else:
        at, n = rng.randrange(len(b)), rng.choice((16, 256, 4096))
        b[at : at + n] = rng.randbytes(len(b[at : at + n]))
    return how, bytes(b)


def outcome(argv: list[str], path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    rc = main(argv)
    err = capsys.readouterr().err
    if rc == 0:
        return "result"
    lines = err.splitlines()
    assert rc == 2 and len(lines) == 1, (argv, rc, err)
    assert lines[0].startswith(f"solo-ilc replay: {path}: "), lines
    return "refused"


@pytest.mark.parametrize("name", [BIN, TLOG])
def test_damaged_real_logs_give_results_or_one_line_refusals(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shared_log(name).read_bytes()
    path = tmp_path / name
    seen: Counter[str] = Counter()
    for i in range(COPIES):
        how, bad = damaged(data, i)
        path.write_bytes(bad)
        seen[f"{how} {outcome(['replay', str(path), *WINDOWS[name]], path, capsys)}"] += 1
        if i % 10 == 0:
            seen[f"--list {outcome(['replay', '--list', str(path)], path, capsys)}"] += 1
    assert sum(v for k, v in seen.items() if not k.startswith("--list")) == COPIES
    with capsys.disabled():
        print(f"\n{name}: {dict(sorted(seen.items()))}")
