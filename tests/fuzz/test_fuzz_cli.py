"""Command-line numbers: any token in a numeric option gives exit 0/1 or a clean exit 2, never a traceback."""

from __future__ import annotations

import contextlib
import io
import warnings

from hypothesis import given, strategies as st

from ffspace.cli import main
import pytest as _pytest

from _fuzz import PAPER_URDF, budget, record

pytestmark = _pytest.mark.fuzz

_numbers = st.one_of(
    st.sampled_from(["-1e-05", "-.5", "-0", "1e400", "-1e400", "nan", "-nan", "inf", "-inf", "1e300",
                     "0x10", "1_000", "", "-", "--", "1e", "+3", " 2", "٣", "1/2", "-1E+2"]),
    st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    st.integers(-10**12, 10**12).map(str),
)


def _run(argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse: a token that is no number at all
            status = exc.code
    return status, err.getvalue()


def _check(category, status, err):
    assert status in (0, 1, 2), err
    assert "Traceback" not in err, err
    if status == 2:
        assert err.strip(), "exit 2 without a message"
        record(category, "clean error")
    else:
        record(category, "accepted")


@budget(60)
@given(st.lists(_numbers, min_size=5, max_size=5), st.lists(_numbers, min_size=0, max_size=5))
def test_eval_numbers(q, v):
    argv = ["eval", str(PAPER_URDF), "--q", *q] + (["--v", *v] if v else [])
    _check("cli numbers", *_run(argv))


@budget(10)
@given(_numbers, st.sampled_from(["--samples", "--seed"]))
def test_check_numbers(value, option):
    try:
        whole = int(value)
    except ValueError:
        whole = None
    # an accepted large --samples would run for minutes: those are held to 2
    if option == "--samples" and whole is not None and 2 < whole <= 100_000:
        value = "2"
    extra = ["--samples", "2"] if option == "--seed" else []
    _check("cli numbers", *_run(["check", str(PAPER_URDF), option, value, *extra]))


@budget(20)
@given(st.lists(_numbers, min_size=8, max_size=8))
def test_mount_numbers(tmp_path_factory, values):
    arm = tmp_path_factory.mktemp("mount") / "arm.urdf"
    arm.write_text(
        '<robot name="a"><link name="r"><inertial><mass value="3"/><inertia ixx="0.1" ixy="0" ixz="0" '
        'iyy="0.1" iyz="0" izz="0.1"/></inertial></link><link name="u"><inertial><origin xyz="0.2 0 0"/>'
        '<mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
        '</link><joint name="j" type="revolute"><parent link="r"/><child link="u"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    out = arm.parent / "s.urdf"
    status, err = _run(["mount", str(arm), "--base-mass", values[0], "--base-inertia", *values[1:4],
                        "--mount-xyz", *values[4:7], "--mount-rpy", values[7], "0", "0", "--spatial",
                        "-o", str(out)])
    _check("cli numbers", status, err)
    assert out.exists() == (status == 0)
