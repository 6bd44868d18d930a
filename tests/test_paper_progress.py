"""The paper's CMA-ES says how it is getting on (`demo --method paper` and `run --method paper`
were silent for 78 s): a line every PROGRESS_EVERY generations to the Optimizer's ``progress``."""

from __future__ import annotations

import re

from dessin.model.pose import load_pose
from dessin.optimize.methods import PROGRESS_EVERY, Optimizer


def test_the_paper_method_reports_its_generations():
    lines: list[str] = []
    suggestion = Optimizer(progress=lines.append).suggest(load_pose("pose3"), "paper", budget="quick")
    generations = suggestion.pose.report["iterations"] if "iterations" in suggestion.pose.report else None
    assert lines, "no progress line"
    for k, line in enumerate(lines, 1):
        found = re.fullmatch(r"paper method \(CMA-ES\): generation (\d+), best objective (\S+)", line)
        assert found and int(found[1]) == k * PROGRESS_EVERY, line
        float(found[2])
    if generations is not None:
        assert len(lines) == generations // PROGRESS_EVERY


def test_the_fast_method_stays_quiet():
    lines: list[str] = []
    Optimizer(progress=lines.append).suggest(load_pose("pose3"), "fast")
    assert lines == []
