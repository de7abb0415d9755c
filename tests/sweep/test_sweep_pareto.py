"""The report's Pareto front of final ITAE, total effort and chattering, on made-up runs
whose front is known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from conftest import made_result, write_results

from solo_ilc.sweep.report import pareto_front, write_report


def test_the_front_is_the_runs_no_other_beats_on_all_three(tmp_path: Path) -> None:
    out = tmp_path / "out"
    write_results(out, [
        # lowest ITAE: on the front
        made_result(0.5, 1.0, True, [10.0, 1.0], effort=5.0, chattering=5.0),
        # least effort and chattering: on the front
        made_result(0.9, 1.0, True, [10.0, 2.0], effort=1.0, chattering=3.0),
        # worse than the first in all three: dominated
        made_result(1.3, 1.0, True, [10.0, 3.0], effort=6.0, chattering=6.0),
        # least of all, but its last pass diverged (cut short): not a candidate
        made_result(1.7, 1.0, True, [1.0, 5.0], effort=0.1, chattering=0.1),
    ])  # fmt: skip
    rep = write_report(out)
    lams = sorted(r.settings["config.arducopter.lambda"] for r in rep.front)
    assert lams == [0.5, 0.9]
    page = rep.html.read_text()
    table = page[page.index('<table id="pareto"') :]
    table = table[: table.index("</table>")]
    assert "2 of 3 runs" in page
    assert '"config.arducopter.lambda": 0.5' in table and '"config.arducopter.lambda": 0.9' in table
    assert "1.3" not in table and "1.7" not in table
    assert '<img src="pareto.png"' in page
    assert (out / "pareto.png").stat().st_size > 1000


def test_ties_are_not_domination_and_one_better_column_is_enough() -> None:
    obj = np.array([
        [1.0, 2.0, 3.0],
        [1.0, 2.0, 3.0],  # the same as the first: neither dominates
        [1.0, 2.0, 2.9],  # better in chattering alone: dominates both above
        [0.5, 9.0, 9.0],  # best ITAE only: on the front
    ])  # fmt: skip
    assert pareto_front(obj).tolist() == [False, False, True, True]
    assert pareto_front(obj[:2]).tolist() == [True, True]
