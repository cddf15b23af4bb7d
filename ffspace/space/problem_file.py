"""Problem files: a free-floating manipulation problem written as TOML.

A problem file names the servicer URDF, the time horizon, the objective, the
boundary conditions and the bounds.  Everything is keyed by the URDF's own
joint names, so a typo or a joint that the URDF lacks is caught here, before
any optimisation.  ``problems/crain_ulrich.toml`` is the paper's problem and
documents every key.

The schema (all tables but ``[model]``, ``[time]``, ``[initial]`` and
``[final]`` are optional)::

    [model]      urdf = "path, relative to the file"; base = "planar" (only
                 for a plain arm URDF); ee_frame = "frame name"
    [time]       t0 = 0.0; tf = 4.0
    [objective]  name = "shoulder" | "base_com" | "attitude" | "effort" |
                 "shoulder + 0.1*effort" ...; or weights = {shoulder = 1.0, ...}
    [initial]    joints = {...}; joint_rates = {...};
                 base_pose = {x, y, theta}; base_twist = {vx, vy, omega}
    [final]      joints = {...}; joint_rates = {...}; base_pose/base_twist
                 (any subset: what is absent is free at tf)
    [bounds]     torque = {joint = max_abs}; position = {joint = [lo, hi]};
                 rate = {joint = max_abs}
    [solver]     formulation = "reduced" | "full"; nlp_solver; tolerance;
                 intervals; degree; max_mesh_iterations; verify_tolerance;
                 switch_times
    [baseline]   kp; kd; settle_tolerance

Angles may be written as numbers or as strings such as ``"pi/2"``,
``"-pi/2"``, ``"0.25*pi"``.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import ProblemFileError
from .objectives import ObjectiveSpec, parse_objective

__all__ = [
    "BaselineOptions",
    "SolverOptions",
    "SpaceProblem",
    "load_problem",
    "parse_problem",
    "read_problem_toml",
    "is_spatial_problem_file",
    "PLANAR_BASE_POSE_KEYS",
    "PLANAR_BASE_TWIST_KEYS",
]

#: Keys of the planar base pose (CM position and attitude, inertial frame).
PLANAR_BASE_POSE_KEYS = ("x", "y", "theta")
#: Keys of the planar base twist (CM velocity and angular rate, inertial frame).
PLANAR_BASE_TWIST_KEYS = ("vx", "vy", "omega")

_TOP_KEYS = {"model", "time", "objective", "initial", "final", "bounds", "solver", "baseline"}
_BOUNDARY_KEYS = {"joints", "joint_rates", "base_pose", "base_twist"}
_ANGLE_RE = re.compile(r"^\s*([+-]?)\s*(?:(\d+(?:\.\d*)?|\.\d+)\s*\*?\s*)?pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$")


@dataclass(frozen=True)
class SolverOptions:
    """How to transcribe and solve the problem.

    Attributes
    ----------
    formulation
        ``"reduced"`` (base translation eliminated through linear-momentum
        conservation) or ``"full"`` (all coordinates are states).
    nlp_solver
        NLP back end passed to :func:`ffspace.ocp.solve`.
    tolerance
        Mesh-refinement tolerance (relative defect of the re-simulation).
    intervals
        Number of mesh intervals of the initial mesh.
    degree
        Collocation points per interval of the initial mesh.
    max_mesh_iterations
        Cap on mesh-refinement iterations.
    verify_tolerance
        Largest relative state error of the re-simulation (the solution's
        controls integrated from x(t0)) for the solution to count as
        verified; ``None`` keeps :class:`ffspace.ocp.VerifyOptions`' default.
    switch_times
        Re-solve once with the switch times of bang-bang torques (and the ends
        of arcs on a bound) as unknowns before refining further
        (:mod:`ffspace.ocp.switching`); ``false`` refines by hp splitting only.
    """

    formulation: str = "reduced"
    nlp_solver: str = "ipopt"
    tolerance: float = 1e-6
    intervals: int = 4
    degree: int = 10
    max_mesh_iterations: int = 8
    verify_tolerance: float | None = None
    switch_times: bool = True


@dataclass(frozen=True)
class BaselineOptions:
    """Gains of the transpose-Jacobian PD baseline (see :mod:`.baseline`).

    Attributes
    ----------
    kp
        Cartesian stiffness on the end-effector position error, N/m.
    kd
        Cartesian damping on the end-effector velocity, N s/m.
    settle_tolerance
        The end effector has settled once its position error stays below
        this distance, m.
    """

    kp: float = 200.0
    kd: float = 170.0
    settle_tolerance: float = 0.01


@dataclass(frozen=True)
class SpaceProblem:
    """A free-floating manipulation problem, as read from a problem file.

    Joint-keyed dictionaries use the URDF joint names.  Nothing here is
    checked against the URDF yet: :meth:`bind` does that.

    Attributes
    ----------
    path
        The problem file (``None`` for a problem built in code).
    urdf
        The servicer URDF, absolute.
    base
        Floating-base kind to add to a plain arm URDF, or ``None``.
    ee_frame
        End-effector frame name, or ``None`` for the model's default.
    t0, tf
        Time horizon, s.
    objective
        The objective (a weighted sum of named terms).
    initial, final
        Boundary conditions: ``{"joints": {...}, "joint_rates": {...},
        "base_pose": {...}, "base_twist": {...}}``; an absent entry is free.
    torque_bounds
        ``{joint: max_abs}``, N m.
    position_bounds
        ``{joint: (lo, hi)}``, rad.
    rate_bounds
        ``{joint: max_abs}``, rad/s.
    solver, baseline
        Options.
    """

    path: Path | None
    urdf: Path
    base: str | None
    ee_frame: str | None
    t0: float
    tf: float
    objective: ObjectiveSpec
    initial: dict[str, dict[str, float]]
    final: dict[str, dict[str, float]]
    torque_bounds: dict[str, float]
    position_bounds: dict[str, tuple[float, float]]
    rate_bounds: dict[str, float] = field(default_factory=dict)
    solver: SolverOptions = SolverOptions()
    baseline: BaselineOptions = BaselineOptions()

    def with_objective(self, objective: str | ObjectiveSpec) -> "SpaceProblem":
        """Return a copy with another objective.

        Parameters
        ----------
        objective
            An objective name, a weighted-sum expression, or a spec.

        Returns
        -------
        SpaceProblem
            The same problem with the new objective.

        Raises
        ------
        ChoiceError
            If a term of the objective is unknown.
        """
        spec = objective if isinstance(objective, ObjectiveSpec) else parse_objective(objective)
        return replace(self, objective=spec)

    def with_solver(self, **changes: Any) -> "SpaceProblem":
        """Return a copy with some solver options changed."""
        return replace(self, solver=replace(self.solver, **changes))

    def bind(self, joint_names: tuple[str, ...], position_limits: dict[str, tuple[float, float]] | None = None,
             effort_limits: dict[str, float] | None = None) -> None:
        """Check the problem against the model's arm joints.

        Every joint named in the file must exist; every joint must have an
        initial and a final position; boundary positions must lie inside
        the position bounds (the file's, else the URDF's).

        Parameters
        ----------
        joint_names
            The arm joints of the servicer, Pinocchio order.
        position_limits
            URDF position limits ``{joint: (lo, hi)}``, used where the file
            gives none.
        effort_limits
            URDF effort limits ``{joint: max_abs}``, used where the file
            gives none.

        Raises
        ------
        ProblemFileError
            Naming the file, the key and the problem.
        """
        self.check_joint_names(joint_names)
        for side in ("initial", "final"):
            missing = [j for j in joint_names if j not in getattr(self, side).get("joints", {})]
            if missing:
                raise ProblemFileError(self.path, f"{side}.joints",
                                       f"no {side} position for joint(s) {', '.join(missing)}")
        self.check_boundary_positions(self.effective_position_bounds(joint_names, position_limits))
        torque = self.effective_torque_bounds(joint_names, effort_limits)
        for name, value in torque.items():
            if not math.isfinite(value) or value <= 0.0:
                raise ProblemFileError(self.path, f"bounds.torque.{name}",
                                       f"needs a positive finite torque bound (N m), got {value!r}")

    def check_joint_names(self, joint_names: tuple[str, ...]) -> None:
        """Check that every joint the file names (boundaries and bounds) is an arm joint.

        Parameters
        ----------
        joint_names
            The arm joints of the servicer, Pinocchio order.

        Raises
        ------
        ProblemFileError
            Naming the first key with an unknown joint, and the valid joints.
        """
        known = set(joint_names)
        listed = ", ".join(joint_names)
        tables = [(f"{side}.{key}", getattr(self, side).get(key, {}))
                  for side in ("initial", "final") for key in ("joints", "joint_rates")]
        tables += [("bounds.torque", self.torque_bounds), ("bounds.position", self.position_bounds),
                   ("bounds.rate", self.rate_bounds)]
        for where, table in tables:
            for name in table:
                if name not in known:
                    raise ProblemFileError(self.path, f"{where}.{name}",
                                           f"the URDF has no arm joint {name!r}; its arm joints are: {listed}")

    def check_boundary_positions(self, limits: dict[str, tuple[float, float]]) -> None:
        """Check that the initial and final joint positions the file gives lie within ``limits``.

        Parameters
        ----------
        limits
            ``{joint: (lo, hi)}``, rad (see :meth:`effective_position_bounds`).

        Raises
        ------
        ProblemFileError
            Naming the first boundary value outside its joint's bounds.
        """
        for side in ("initial", "final"):
            for name, value in getattr(self, side).get("joints", {}).items():
                lo, hi = limits[name]
                if not lo <= value <= hi:
                    raise ProblemFileError(
                        self.path, f"{side}.joints.{name}",
                        f"{value:g} rad is outside the joint's position bounds [{lo:g}, {hi:g}] rad")

    def effective_position_bounds(self, joint_names: tuple[str, ...],
                                  position_limits: dict[str, tuple[float, float]] | None = None
                                  ) -> dict[str, tuple[float, float]]:
        """Return ``{joint: (lo, hi)}``: the file's bound, else the URDF's, else unbounded."""
        out = {}
        for name in joint_names:
            if name in self.position_bounds:
                out[name] = self.position_bounds[name]
            elif position_limits and name in position_limits:
                out[name] = tuple(float(x) for x in position_limits[name])
            else:
                out[name] = (-math.inf, math.inf)
        return out

    def effective_torque_bounds(self, joint_names: tuple[str, ...],
                                effort_limits: dict[str, float] | None = None) -> dict[str, float]:
        """Return ``{joint: max_abs}``: the file's bound, else the URDF's effort limit."""
        out = {}
        for name in joint_names:
            if name in self.torque_bounds:
                out[name] = self.torque_bounds[name]
            elif effort_limits and name in effort_limits and math.isfinite(effort_limits[name]) \
                    and effort_limits[name] > 0:
                out[name] = float(effort_limits[name])
            else:
                raise ProblemFileError(self.path, f"bounds.torque.{name}",
                                       "no torque bound in the file and no positive effort limit in the URDF")
        return out


def _angle(value: Any, path: Path | None, key: str) -> float:
    """A number, or a string such as ``"pi/2"`` or ``"-0.25*pi"``."""
    if isinstance(value, bool):
        raise ProblemFileError(path, key, f"expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        x = float(value)
    elif isinstance(value, str):
        match = _ANGLE_RE.match(value)
        if not match:
            raise ProblemFileError(path, key, f"expected a number or a multiple of pi such as 'pi/2', got {value!r}")
        sign, factor, divisor = match.groups()
        x = (float(factor) if factor else 1.0) * math.pi / (float(divisor) if divisor else 1.0)
        x = -x if sign == "-" else x
    else:
        raise ProblemFileError(path, key, f"expected a number, got {value!r}")
    if not math.isfinite(x):
        raise ProblemFileError(path, key, f"expected a finite number, got {value!r}")
    return x


def _table(raw: dict, key: str, path: Path | None, where: str) -> dict:
    value = raw.get(key, {})
    if not isinstance(value, dict):
        raise ProblemFileError(path, f"{where}{key}", "expected a table")
    return value


def _check_keys(table: dict, allowed: set[str] | tuple[str, ...], path: Path | None, where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ProblemFileError(path, f"{where}{unknown[0]}",
                               f"unknown key; valid keys here: {', '.join(sorted(allowed))}")


def _numbers(table: dict, path: Path | None, where: str) -> dict[str, float]:
    if not isinstance(table, dict):
        raise ProblemFileError(path, where, "expected a table of numbers")
    return {name: _angle(v, path, f"{where}.{name}") for name, v in table.items()}


def _boundary(raw: dict, side: str, path: Path | None) -> dict[str, dict[str, float]]:
    table = _table(raw, side, path, "")
    _check_keys(table, _BOUNDARY_KEYS, path, f"{side}.")
    out: dict[str, dict[str, float]] = {}
    for key in ("joints", "joint_rates"):
        if key in table:
            out[key] = _numbers(table[key], path, f"{side}.{key}")
    for key, allowed in (("base_pose", PLANAR_BASE_POSE_KEYS), ("base_twist", PLANAR_BASE_TWIST_KEYS)):
        if key in table:
            values = _numbers(table[key], path, f"{side}.{key}")
            _check_keys(values, allowed, path, f"{side}.{key}.")
            out[key] = values
    return out


def parse_problem(raw: dict, path: Path | None = None, base_dir: Path | None = None) -> SpaceProblem:
    """Build a :class:`SpaceProblem` from a parsed TOML document.

    Parameters
    ----------
    raw
        The document, as from :func:`tomllib.load`.
    path
        The file it came from, for messages.
    base_dir
        Directory that relative paths are taken from (default: the file's).

    Returns
    -------
    SpaceProblem
        The problem, not yet checked against the URDF.

    Raises
    ------
    ProblemFileError
        On a missing or malformed key.
    ChoiceError
        On an unknown objective or solver option.
    """
    from ..errors import ChoiceError

    base_dir = base_dir if base_dir is not None else (path.parent if path else Path.cwd())
    _check_keys(raw, _TOP_KEYS, path, "")
    model = _table(raw, "model", path, "")
    _check_keys(model, {"urdf", "base", "ee_frame"}, path, "model.")
    if "urdf" not in model or not isinstance(model["urdf"], str):
        raise ProblemFileError(path, "model.urdf", "missing: the path of the servicer URDF")
    urdf = Path(model["urdf"])
    urdf = urdf if urdf.is_absolute() else (base_dir / urdf)
    urdf = urdf.resolve()
    if not urdf.is_file():
        raise ProblemFileError(path, "model.urdf", f"no such file: {urdf}")
    base = model.get("base")
    if base is not None and base not in ("planar", "spatial"):
        raise ChoiceError("model.base", base, ["planar", "spatial"])

    time = _table(raw, "time", path, "")
    _check_keys(time, {"t0", "tf"}, path, "time.")
    if "tf" not in time:
        raise ProblemFileError(path, "time.tf", "missing: the final time, s")
    t0 = _angle(time.get("t0", 0.0), path, "time.t0")
    tf = _angle(time["tf"], path, "time.tf")
    if not tf > t0:
        raise ProblemFileError(path, "time.tf", f"the final time {tf:g} s must exceed t0 = {t0:g} s")

    obj = _table(raw, "objective", path, "")
    _check_keys(obj, {"name", "weights"}, path, "objective.")
    if "weights" in obj and "name" in obj:
        raise ProblemFileError(path, "objective", "give either 'name' or 'weights', not both")
    if "weights" in obj:
        weights = _numbers(obj["weights"], path, "objective.weights")
        objective = ObjectiveSpec.from_weights(weights)
    else:
        objective = parse_objective(obj.get("name", "shoulder"))

    initial = _boundary(raw, "initial", path)
    final = _boundary(raw, "final", path)

    bounds = _table(raw, "bounds", path, "")
    _check_keys(bounds, {"torque", "position", "rate"}, path, "bounds.")
    torque = _numbers(bounds.get("torque", {}), path, "bounds.torque")
    for name, value in torque.items():
        if value <= 0:
            raise ProblemFileError(path, f"bounds.torque.{name}", f"needs a positive bound (N m), got {value:g}")
    rate = _numbers(bounds.get("rate", {}), path, "bounds.rate")
    position: dict[str, tuple[float, float]] = {}
    for name, pair in (bounds.get("position", {}) or {}).items():
        key = f"bounds.position.{name}"
        if not isinstance(pair, list) or len(pair) != 2:
            raise ProblemFileError(path, key, "expected [lower, upper] in rad")
        lo, hi = (_angle(v, path, key) for v in pair)
        if not lo < hi:
            raise ProblemFileError(path, key, f"lower bound {lo:g} is not below upper bound {hi:g}")
        position[name] = (lo, hi)

    solver_raw = _table(raw, "solver", path, "")
    _check_keys(solver_raw, set(SolverOptions.__dataclass_fields__), path, "solver.")
    if not isinstance(solver_raw.get("switch_times", True), bool):
        raise ProblemFileError(path, "solver.switch_times",
                               f"expected true or false, got {solver_raw['switch_times']!r}")
    solver = SolverOptions(**solver_raw)
    if solver.formulation not in ("reduced", "full"):
        raise ChoiceError("solver.formulation", solver.formulation, ["reduced", "full"])
    baseline_raw = _table(raw, "baseline", path, "")
    _check_keys(baseline_raw, set(BaselineOptions.__dataclass_fields__), path, "baseline.")
    baseline = BaselineOptions(**{k: float(v) for k, v in baseline_raw.items()})

    return SpaceProblem(
        path=path, urdf=urdf, base=base, ee_frame=model.get("ee_frame"), t0=t0, tf=tf,
        objective=objective, initial=initial, final=final, torque_bounds=torque,
        position_bounds=position, rate_bounds=rate, solver=solver, baseline=baseline,
    )


def read_problem_toml(path: str | Path) -> dict[str, Any]:
    """The raw table of a problem file, before any key is checked.

    Parameters
    ----------
    path
        The TOML file.

    Returns
    -------
    dict
        The parsed TOML document.

    Raises
    ------
    ProblemFileError
        If the file does not exist, cannot be read or is not TOML.
    """
    path = Path(path)
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise ProblemFileError(path, None, "no such problem file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(path, None, f"not valid TOML: {exc}") from None
    except OSError as exc:
        raise ProblemFileError(path, None, f"cannot read: {exc.strerror}") from None


def load_problem(path: str | Path, objective: str | None = None) -> SpaceProblem:
    """Read a problem file.

    Parameters
    ----------
    path
        The TOML file.
    objective
        Overrides the file's objective (``--objective`` on the command line).

    Returns
    -------
    SpaceProblem
        The problem, not yet checked against the URDF (see
        :meth:`SpaceProblem.bind`).

    Raises
    ------
    ProblemFileError
        If the file cannot be read, is not TOML, or is malformed.
    ChoiceError
        On an unknown objective.
    """
    path = Path(path)
    problem = parse_problem(read_problem_toml(path), path=path.resolve())
    if objective is not None:
        problem = problem.with_objective(objective)
    return problem


def is_spatial_problem_file(path: str | Path) -> bool:
    """Whether a problem file is for a spatial base (so :func:`solve_spatial_file` takes it).

    True when the file has a ``[target]`` table, a spatial ``[initial] base_pose``,
    ``model.base = "spatial"``, or its URDF's own root joint is ``floating``.

    Parameters
    ----------
    path
        The TOML file.

    Returns
    -------
    bool

    Raises
    ------
    ProblemFileError
        If the file cannot be read or is not TOML.
    """
    path = Path(path)
    raw = read_problem_toml(path)
    if "target" in raw:
        return True
    pose = (raw.get("initial") or {}).get("base_pose") if isinstance(raw.get("initial"), dict) else None
    if isinstance(pose, dict) and set(pose) - {"x", "y", "theta"}:
        return True
    model = raw.get("model") if isinstance(raw.get("model"), dict) else {}
    if model.get("base") == "spatial":
        return True
    urdf = model.get("urdf")
    if isinstance(urdf, str):
        urdf_path = Path(urdf) if Path(urdf).is_absolute() else path.resolve().parent / urdf
        try:
            from ..model.urdf import urdf_joint_types

            joint_types = urdf_joint_types(urdf_path)
        except Exception:  # noqa: BLE001 - an unreadable URDF is reported by the solver proper
            return False
        return "floating" in joint_types.values()
    return False
