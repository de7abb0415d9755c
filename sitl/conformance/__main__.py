"""``python -m sitl.conformance [FOLDER] [TEST ...]``: the conformance table, SITL / ours."""

from __future__ import annotations

import argparse
from pathlib import Path

from sitl.conformance.compare import compare
from sitl.conformance.recordings import TESTS

_DEFAULT = Path(__file__).resolve().parents[2].parent / "shared" / "conformance"


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m sitl.conformance", description=__doc__)
    ap.add_argument("folder", nargs="?", type=Path, default=_DEFAULT)
    ap.add_argument("tests", nargs="*", help=f"some of {', '.join(TESTS)} (default: all)")
    a = ap.parse_args()
    if unknown := sorted(set(a.tests) - set(TESTS)):
        ap.error(f"unknown tests {unknown}: choose from {', '.join(TESTS)}")
    print("| metric | SITL | ours |\n|---|---|---|")
    for row in compare(a.folder, tuple(a.tests) or TESTS):
        print(f"| {row.key} | {row.sitl:.4g} | {row.ours:.4g} |")


if __name__ == "__main__":
    main()
