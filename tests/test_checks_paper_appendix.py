"""Appendix A of Crain & Ulrich, as printed, against the model and an independent derivation."""

from pathlib import Path

import numpy as np
import pytest

from ffspace.checks.paper_appendix import (
    ERRATA,
    PRINTED_C,
    PRINTED_M,
    PaperParameters,
    derive_from_paper_jacobians,
    evaluate_printed,
    run_appendix_check,
)

ROBOT = Path(__file__).resolve().parents[1] / "robots" / "crain_ulrich_2dof.urdf"


@pytest.fixture(scope="module")
def report():
    return run_appendix_check(ROBOT, samples=120, seed=3)


def _random_states(n, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.5, 1.5, (n, 5))
    v = rng.normal(size=(n, 5))
    return q, v


def test_all_fifty_entries_are_transcribed():
    names = set(PRINTED_M) | set(PRINTED_C)
    expected = {f"{m}{i}{j}" for m in "MC" for i in range(1, 6) for j in range(1, 6)}
    assert names == expected


def test_table1_is_read_from_the_urdf(report):
    assert report.parameters == PaperParameters.table1()


def test_only_m44_and_c34_disagree(report):
    assert report.disagree == ["M44", "C34"]
    assert report.unexplained == []
    agreeing = [e for e in report.entries if e.agree]
    assert len(agreeing) == 48
    assert all(e.max_abs_diff <= 1e-9 * 400 for e in agreeing)  # |M33| ~ 400 kg m^2
    # The disagreements are not rounding: they are of the size of the entries.
    by_name = {e.name: e for e in report.entries}
    assert by_name["M44"].max_abs_diff > 1.0
    assert by_name["C34"].max_abs_diff > 1.0


def test_independent_derivation_matches_the_model(report):
    assert report.references_agree, report.reference_checks
    assert set(report.reference_checks) >= {
        "M (eqs. 16-18, 22-24)",
        "C (Christoffel of the derived M)",
        "tau_r at the shoulder (corrected eq. 36)",
        "tau_r about the base CM (corrected eq. 36)",
    }


def test_errata_corrections_match_the_derivation_without_pinocchio():
    params = PaperParameters.table1()
    reference = derive_from_paper_jacobians(params)
    q, v = _random_states(40, 11)
    m_ref = np.stack([np.array(reference["M"](x)) for x in q], axis=2)
    c_ref = np.stack([np.array(reference["C"](a, b)) for a, b in zip(q, v)], axis=2)
    for erratum in ERRATA:
        if not erratum.is_entry:
            continue
        row, col = int(erratum.name[1]) - 1, int(erratum.name[2]) - 1
        ref = (m_ref if erratum.name[0] == "M" else c_ref)[row, col]
        corrected = evaluate_printed(erratum.corrected, params, q, v)
        printed = evaluate_printed(erratum.printed, params, q, v)
        assert np.max(np.abs(corrected - ref)) < 1e-10
        assert np.max(np.abs(printed - ref)) > 1e-3


def test_printed_m44_exceeds_the_truth_by_the_duplicated_term():
    params = PaperParameters.table1()
    q, v = _random_states(20, 5)
    printed = evaluate_printed("M44", params, q, v)
    corrected = evaluate_printed(next(e for e in ERRATA if e.name == "M44").corrected, params, q, v)
    duplicated = evaluate_printed("m2*(L1*C1 + a2*C2)**2", params, q, v)
    np.testing.assert_allclose(printed - corrected, duplicated, atol=1e-12)


def test_equation_errata_are_reported(report):
    names = [e.name for e in report.errata]
    assert names[:2] == ["M44", "C34"]
    assert "eq. (36)" in names and "eq. (15)" in names
    eq36 = next(e for e in report.errata if e.name == "eq. (36)")
    assert "dimensionally inconsistent" in eq36.reason


def test_json_contract(report):
    data = report.to_dict()
    assert data["urdf"] == str(ROBOT)
    assert data["samples"] == 120
    assert len(data["entries"]) == 50
    first = data["entries"][0]
    assert set(first) == {"name", "matrix", "row", "col", "max_abs_diff", "agree"}
    assert (first["name"], first["matrix"], first["row"], first["col"]) == ("M11", "M", 1, 1)
    assert data["disagree"] == ["M44", "C34"]
    assert all(set(e) == {"name", "printed", "corrected", "reason"} for e in data["errata"])


def test_a_modified_robot_is_checked_with_its_own_parameters(tmp_path):
    text = ROBOT.read_text().replace('<mass value="1100.0"/>', '<mass value="900.0"/>')
    urdf = tmp_path / "heavier.urdf"
    urdf.write_text(text)
    report = run_appendix_check(urdf, samples=30, seed=1)
    assert report.parameters.m0 == 900.0
    assert report.disagree == ["M44", "C34"]
