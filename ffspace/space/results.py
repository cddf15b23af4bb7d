"""Results directories written atomically.

Everything a run produces goes into a temporary sibling of the output
directory; only when all of it is written does the temporary directory take
the output directory's place.  A failed or interrupted run therefore leaves
the output directory as it was, never half-written.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._io import temporary_sibling_dir
from ..errors import FFSpaceError

__all__ = ["atomic_output_dir", "write_json", "json_safe", "verification_record", "contract_status",
           "contract_record"]

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step with Linux ``renameat2``; False if unsupported."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    rc = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return rc == 0


@contextlib.contextmanager
def atomic_output_dir(out_dir: str | os.PathLike[str]) -> Iterator[Path]:
    """Write a results directory atomically.

    Parameters
    ----------
    out_dir
        The directory the results should end up in; it may exist (it is
        then replaced as a whole) and its parent is created if needed.

    Yields
    ------
    pathlib.Path
        A fresh temporary directory next to ``out_dir`` to write into.

    Raises
    ------
    FFSpaceError
        If ``out_dir`` exists and is not a directory, or cannot be created.
    """
    out_dir = Path(out_dir).absolute()
    if out_dir.exists() and not out_dir.is_dir():
        raise FFSpaceError(f"{out_dir}: exists and is not a directory")
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_sibling_dir(out_dir)  # also removes what killed runs left
    except OSError as exc:
        raise FFSpaceError(f"{out_dir}: cannot create the results directory: {exc.strerror}") from None
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    os.chmod(tmp, 0o755)
    if not out_dir.exists():
        os.rename(tmp, out_dir)
        return
    if _exchange(tmp, out_dir):
        shutil.rmtree(tmp, ignore_errors=True)  # now holds the old results
        return
    old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".old", dir=out_dir.parent))
    os.rmdir(old)
    os.rename(out_dir, old)
    os.rename(tmp, out_dir)
    shutil.rmtree(old, ignore_errors=True)


def json_safe(value: Any) -> Any:
    """Turn numpy scalars/arrays, paths and non-finite floats into plain JSON values.

    Parameters
    ----------
    value
        Nested dicts, lists and tuples of numbers, strings, numpy values and paths.

    Returns
    -------
    object
        The same structure of JSON types; non-finite floats become ``None``
        (JSON has no NaN or infinity), paths their text.
    """
    import numpy as np

    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON (see :func:`json_safe`).

    Parameters
    ----------
    path
        The output file; its folder must exist.
    data
        What to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.write_text(json.dumps(json_safe(data), indent=2) + "\n", encoding="utf-8")
    return path


def verification_record(verification: Any) -> dict[str, float | None]:
    """The ``verification`` entry of ``solution.json``.

    Parameters
    ----------
    verification
        A :class:`ffspace.ocp.Verification`, or ``None`` when the solve was
        not re-simulated.

    Returns
    -------
    dict
        ``max_state_error``, ``final_state_error`` and
        ``max_constraint_violation`` (the larger of the path and boundary
        violations); all ``None`` without a verification.
    """
    if verification is None:
        return {"max_state_error": None, "final_state_error": None, "max_constraint_violation": None}
    return {
        "max_state_error": float(verification.max_state_error),
        "final_state_error": float(verification.final_state_error),
        "max_constraint_violation": float(max(verification.max_path_violation,
                                              verification.max_boundary_violation)),
    }


def contract_status(solution: Any, checks_passed: bool = True) -> str:
    """The ``status`` word of ``solution.json``, the same for planar and spatial bases.

    Parameters
    ----------
    solution
        An :class:`ffspace.ocp.Solution`.
    checks_passed
        Further checks of the caller (the spatial base's numeric-Pinocchio
        re-simulation); False makes a verified solution ``"unverified"``.

    Returns
    -------
    str
        ``"optimal"`` (converged, verified and checked), ``"unverified"``
        (converged, not verified), ``"infeasible"`` (the solver says so), or the
        solver's own status for any other failure -- never ``"optimal"`` then.
    """
    if solution.success:
        return "optimal" if solution.verified and checks_passed else "unverified"
    raw = str(solution.status)
    if "infeasib" in raw.lower():
        return "infeasible"
    return raw if raw != "optimal" else "failed"


def contract_record(problem: Any, solution: Any, status: str, timing: dict, attitude_final_rad: float,
                    attitude_max_abs_rad: float, urdf: Any) -> dict:
    """The keys of ``solution.json`` that planar and spatial bases share.

    Parameters
    ----------
    problem
        The space problem (objective, t0, tf, solver options, path).
    solution
        The :class:`ffspace.ocp.Solution`.
    status
        From :func:`contract_status`.
    timing
        ``build_s``, ``solve_s``, ``total_s``.
    attitude_final_rad, attitude_max_abs_rad
        Base attitude displacement at tf and its peak.
    urdf
        The servicer's URDF path.

    Returns
    -------
    dict
        The caller adds its base's own entries (mesh, metrics, ...).
    """
    return {
        "status": status,
        "objective_name": problem.objective.name,
        "objective": float(solution.objective),
        "t0": float(problem.t0),
        "tf": float(problem.tf),
        "verified": bool(solution.verified),
        "verification": verification_record(solution.verification),
        "timing": dict(timing),
        "attitude": {"final_rad": attitude_final_rad, "max_abs_rad": attitude_max_abs_rad},
        "nlp_solver": problem.solver.nlp_solver,
        "solver_status": str(solution.status),
        "urdf": str(urdf),
        "problem_file": None if problem.path is None else str(problem.path),
    }
