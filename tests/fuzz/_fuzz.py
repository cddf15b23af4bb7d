"""Shared helpers of the fuzz suite: budgets, outcome counts, paths.

Every generated case must end in a clean outcome -- exit 0, or exit 2 with one
line naming the problem -- never a traceback or a half-written output.  The
examples are derandomised (the same cases every run, so CI is reproducible)
and each test has a fixed ``max_examples``; ``FFSPACE_FUZZ_SCALE`` multiplies
the budget for a longer local run.  Every test module is marked ``fuzz``
(``pytest -m fuzz`` runs the suite alone, ``-m "not fuzz"`` skips it).
"""

from __future__ import annotations

import os
from collections import Counter, defaultdict
from pathlib import Path

from hypothesis import HealthCheck, settings

REPO_DIR = Path(__file__).resolve().parents[2]
PAPER_URDF = REPO_DIR / "robots" / "crain_ulrich_2dof.urdf"
PAPER_PROBLEM = REPO_DIR / "problems" / "crain_ulrich.toml"

SCALE = float(os.environ.get("FFSPACE_FUZZ_SCALE", "1"))

#: outcome counts per category, e.g. OUTCOMES["urdf"]["clean error"]
OUTCOMES: dict[str, Counter] = defaultdict(Counter)


def budget(n: int) -> settings:
    """Hypothesis settings: ``n`` (scaled) derandomised examples, no deadline."""
    return settings(max_examples=max(1, int(n * SCALE)), derandomize=True, deadline=None,
                    database=None, suppress_health_check=list(HealthCheck))


def record(category: str, outcome: str) -> None:
    """Count one generated case's outcome for the summary."""
    OUTCOMES[category]["cases"] += 1
    OUTCOMES[category][outcome] += 1


def summary(terminalreporter) -> None:
    """Write the outcome counts per category (called from tests/conftest.py)."""
    if not OUTCOMES:
        return
    terminalreporter.write_sep("-", "fuzz suite")
    for category, counts in sorted(OUTCOMES.items()):
        rest = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()) if k != "cases")
        terminalreporter.write_line(f"{category}: {counts['cases']} cases ({rest})")
