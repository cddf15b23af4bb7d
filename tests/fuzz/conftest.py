"""The standing fuzz suite: fixed seed, bounded budget, counts per category in the summary.

Every generated case must end in a clean outcome -- exit 0, or exit 2 with one
line naming the problem -- never a traceback or a half-written output.  The
examples are derandomised (the same cases every run, so CI is reproducible)
and each test has a fixed ``max_examples``; ``FFSPACE_FUZZ_SCALE`` multiplies
the budget for a longer local run.
"""

from __future__ import annotations

import os
import pytest

from _fuzz import OUTCOMES

def pytest_collection_modifyitems(items):
    here = os.path.dirname(__file__)
    for item in items:
        if str(item.fspath).startswith(here):
            item.add_marker(pytest.mark.fuzz)


def pytest_terminal_summary(terminalreporter):
    if not OUTCOMES:
        return
    terminalreporter.write_sep("-", "fuzz suite")
    for category, counts in sorted(OUTCOMES.items()):
        rest = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()) if k != "cases")
        terminalreporter.write_line(f"{category}: {counts['cases']} cases ({rest})")
