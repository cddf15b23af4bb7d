"""Tests of ffspace.space.record: the status word of solution.json."""

from __future__ import annotations

def test_contract_status_words():
    from types import SimpleNamespace as NS

    from ffspace.space.record import contract_status

    assert contract_status(NS(success=True, verified=True, status="Solve_Succeeded")) == "optimal"
    assert contract_status(NS(success=True, verified=True, status="x"), checks_passed=False) == "unverified"
    assert contract_status(NS(success=True, verified=False, status="Solve_Succeeded")) == "unverified"
    assert contract_status(NS(success=False, verified=False, status="Infeasible_Problem_Detected")) == "infeasible"
    assert contract_status(NS(success=False, verified=False, status="Maximum_Iterations_Exceeded")) \
        == "Maximum_Iterations_Exceeded"
    assert contract_status(NS(success=False, verified=True, status="optimal")) == "failed"
