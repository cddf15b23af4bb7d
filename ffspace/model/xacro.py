"""Xacro input: a ``.xacro`` robot description expanded to URDF, without ROS.

``ffspace mount ARM.urdf.xacro`` and ``ffspace check ARM.urdf.xacro`` read the
expansion where they would read a URDF (:func:`urdf_input`): macros,
properties, ``<xacro:arg>`` (set with ``--xacro-arg NAME:=VALUE``), includes,
conditionals and ``$(find NAME)`` are expanded as ROS's xacro does.

``$(find NAME)`` is resolved by :meth:`ffspace.model.meshes.MeshPolicy.package_folder`:
the places a ``package://NAME/`` mesh is looked for (``--package-dir``,
``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``, ``--mesh-dir``, the file's own
package, the ROS packages installed in this Python environment), never a search
up the folder tree and never through a link out of the folder found.  A mesh
path that ``$(find NAME)`` made absolute is written back as
``package://NAME/...``, so the mesh policy judges it as it judges any package
mesh.  Every file the expansion reads (includes, ``xacro.load_yaml``) must lie
inside what the mesh policy allows (the xacro's folder tree, the package
folders named or found); anything else is refused, so nothing from outside
what the user pointed at gets into a servicer file.

Library: PyPI ``xacro`` (2.2, the ROS xacro itself, released on PyPI; one
dependency, PyYAML, which ffspace's environment has anyway) rather than
``xacrodoc`` (2.0.2).  Both expand the same language -- ``xacrodoc`` runs this
very ``xacro`` inside -- and both expanded the macros, arguments, includes,
``$(find)`` and ``package://`` of tests/test_model_xacro.py's arm and of rtb-data's
Interbotix PincherX-100 to the same links and joints, with two differences
that decided it: ``XacroDoc.from_file`` compiles the file's text with no file
of origin, so a relative ``<xacro:include filename="parts/links.xacro"/>``
resolved against the working folder and failed from anywhere else
(``No such file or directory: ././parts/links.xacro``); and it rewrites every
``package://`` mesh into an absolute ``file://`` path, which the mesh policy
would then judge as a plain file, not as a package's.  It also finds packages
by walking up the folder tree and through rospkg's global search (the search
:class:`~ffspace.model.meshes.MeshPolicy` refuses), patches xacro's ``$(find)``
for the whole process, and brings rospkg, catkin-pkg and docutils along; what
it adds over ``xacro`` (MJCF export, mesh copying) ffspace does not need.  With
``xacro`` alone, ``$(find)`` is ffspace's one rule, set for one expansion at a time.

Expanding a xacro evaluates its ``${...}`` expressions (with xacro's own
restricted evaluator, as ROS does): expand files you would give ROS.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
import threading
import warnings
import xml.parsers.expat
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import FFSpaceError, ModelError
from .meshes import MeshPolicy, MeshRefused

__all__ = ["XacroError", "XacroExpansion", "UrdfInput", "is_xacro", "parse_xacro_arg", "expand_xacro",
           "urdf_input"]

# xacro keeps its state (the file and macro stacks, the includes read, the arguments) in
# module globals: one expansion at a time
_LOCK = threading.Lock()

_ARG_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class XacroError(ModelError):
    """A xacro file that does not expand: one line naming the file and the macro, argument or include."""


def is_xacro(path: str | os.PathLike[str]) -> bool:
    """Whether a robot description file is xacro (its name ends in ``.xacro``: ``arm.urdf.xacro``, ``arm.xacro``).

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    bool
    """
    return os.fspath(path).lower().endswith(".xacro")


def parse_xacro_arg(text: str) -> tuple[str, str]:
    """One ``--xacro-arg`` value, ``NAME:=VALUE`` (as on xacro's command line), as ``(NAME, VALUE)``.

    Parameters
    ----------
    text
        The option's value.

    Returns
    -------
    tuple of str

    Raises
    ------
    XacroError
        If it is not ``NAME:=VALUE`` with a name xacro accepts.
    """
    name, sep, value = text.partition(":=")
    if not sep or not _ARG_NAME.match(name):
        raise XacroError(f"--xacro-arg {text!r}: expected NAME:=VALUE (e.g. prefix:=left_), NAME a xacro "
                         "argument name")
    return name, value


@dataclass(frozen=True)
class XacroExpansion:
    """A xacro file expanded to URDF text.

    Attributes
    ----------
    source
        The xacro file.
    text
        The URDF.
    files
        Every file the expansion read, the source first (its real paths).
    packages
        The packages ``$(find NAME)`` resolved: name -> folder.
    """

    source: Path
    text: str
    files: tuple[Path, ...]
    packages: dict[str, Path] = field(default_factory=dict)


def _args_dict(args: Mapping[str, str] | Iterable[str | tuple[str, str]]) -> dict[str, str]:
    if isinstance(args, Mapping):
        return {str(k): str(v) for k, v in args.items()}
    out: dict[str, str] = {}
    for item in args:
        name, value = parse_xacro_arg(item) if isinstance(item, str) else item
        out[name] = value
    return out


def _location(xacro: Any, source: Path) -> str:
    """Where xacro was when it failed: the macro being expanded and the file, from its own stacks."""
    parts = []
    macros = [m.body.getAttribute("name") for m in reversed(xacro.macrostack or []) if m.body is not None]
    if macros:
        parts.append(f"in macro {macros[0]!r}" + (f" (called from {', '.join(map(repr, macros[1:]))})"
                                                    if len(macros) > 1 else ""))
    files = [f for f in (xacro.filestack or []) if f]
    if files and Path(files[-1]).resolve() != source.resolve():
        parts.append(f"in included file {files[-1]}")
    return ", ".join(parts)


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in str(text).splitlines() if line.strip())


def _describe(exc: BaseException, xacro: Any) -> str:
    """Xacro's exception as what went wrong, in words a user acts on."""
    from xacro.substitution_args import ArgException

    inner = getattr(exc, "exc", None)
    if isinstance(inner, ArgException):
        return f"argument {str(inner)!r} is not set and has no default: give it with --xacro-arg {inner}:=VALUE"
    if isinstance(inner, OSError):
        return f"include {getattr(inner, 'filename', None) or str(inner)!r} not found ({inner.strerror or inner})"
    if isinstance(inner, XacroError):
        return inner.args[0]
    if isinstance(exc, xml.parsers.expat.ExpatError):
        return f"malformed XML ({exc})"
    text = _one_line(str(exc)) or type(exc).__name__
    unknown = re.fullmatch(r"unknown macro name: xacro:(\S+)", text)
    if unknown:
        return f"unknown macro {unknown.group(1)!r} (no <xacro:macro name=\"{unknown.group(1)}\"> before its use)"
    undefined = re.fullmatch(r"Undefined parameters \[(.*)\]", text)
    if undefined:
        return f"parameter(s) {undefined.group(1)} not given in the call and without a default"
    return text


class _Arguments(dict):
    """xacro's argument table, noting every name the file declares (``<xacro:arg>``) or reads (``$(arg)``)."""

    def __init__(self, given: Mapping[str, str]) -> None:
        super().__init__(given)
        self.seen: set[str] = set()

    def __contains__(self, name: object) -> bool:
        self.seen.add(str(name))
        return super().__contains__(name)

    def __getitem__(self, name: str) -> str:
        self.seen.add(str(name))
        return super().__getitem__(name)


class _FindFailed(Exception):
    """Raised inside xacro by ``$(find NAME)``: carries ffspace's own message."""


def expand_xacro(path: str | os.PathLike[str], args: Mapping[str, str] | Iterable[str | tuple[str, str]] = (),
                 package_dirs: Sequence[str | os.PathLike[str]] = (),
                 mesh_dirs: Sequence[str | os.PathLike[str]] = ()) -> XacroExpansion:
    """Expand a xacro file to URDF text.

    Parameters
    ----------
    path
        The xacro file.
    args
        Values of its ``<xacro:arg>`` arguments: a mapping, or ``"NAME:=VALUE"`` strings.
    package_dirs, mesh_dirs
        Where ``$(find NAME)`` looks, as for ``package://NAME/`` meshes
        (:class:`~ffspace.model.meshes.MeshPolicy`).

    Returns
    -------
    XacroExpansion

    Warns
    -----
    UserWarning
        For an argument given that the file neither declares nor reads (a misspelt name, most
        likely: xacro ignores it), naming the file's arguments; for xacro's own warnings.

    Raises
    ------
    XacroError
        One line naming the file and the macro, argument or include: a file that
        is not there, malformed XML, an unknown macro, an argument without a value,
        an include not found or outside the allowed folders, a package
        ``$(find NAME)`` does not find, an expression that does not evaluate.
    """
    import xacro
    from xacro import substitution_args

    source = Path(path)
    if not source.is_file():
        raise XacroError(f"{source}: {'not a file' if source.exists() else 'file not found'}")
    mappings = _Arguments(_args_dict(args))
    policy = MeshPolicy(source, tuple(package_dirs), tuple(mesh_dirs), check_content=False)
    found: dict[str, Path] = {}

    def find(package: str) -> str:
        try:
            folder = policy.package_folder(str(package))
        except MeshRefused as exc:
            # the message already names the xacro file; xacro wraps what we raise
            raise _FindFailed(str(exc).removeprefix(f"{source}: ")) from None
        found[str(package)] = folder
        return str(folder)

    def warn(*parts: object, **_: object) -> None:
        warnings.warn(f"{source}: xacro: {_one_line(' '.join(map(str, parts)))}", stacklevel=2)

    saved = (substitution_args._eval_find, substitution_args._eval_dict.get("find"), xacro.warning,
             xacro.print_location, xacro.verbosity)
    with _LOCK:
        substitution_args._eval_find = find
        substitution_args._eval_dict["find"] = find
        xacro.warning = warn
        xacro.print_location = lambda: None
        try:
            doc = xacro.process_file(str(source), mappings=mappings, verbosity=0)
        except Exception as exc:  # xacro raises its own and any library error, wrapped or not
            inner: Any = exc
            while inner is not None and not isinstance(inner, _FindFailed):
                inner = getattr(inner, "exc", None)
            what = inner.args[0] if isinstance(inner, _FindFailed) else _describe(exc, xacro)
            where = _location(xacro, source)
            raise XacroError(f"{source}: xacro: {where + ': ' if where else ''}{_one_line(what)}") from None
        finally:
            (substitution_args._eval_find, substitution_args._eval_dict["find"], xacro.warning,
             xacro.print_location, xacro.verbosity) = saved
        read = [Path(f) for f in dict.fromkeys(xacro.all_includes)]
    unused = [name for name in _args_dict(args) if name not in mappings.seen]
    if unused:
        declared = ", ".join(sorted(mappings.seen)) or "none"
        warnings.warn(f"{source}: --xacro-arg {', '.join(unused)}: the file declares and reads no such argument, so "
                      f"it is ignored (its arguments: {declared})", stacklevel=2)
    files = [source.resolve()]
    for item in read:
        real = (source.parent / item).resolve() if not item.is_absolute() else item.resolve()
        if not (policy.allows(real) or any(real == p or p in real.parents for p in found.values())):
            raise XacroError(f"{source}: xacro: include {os.fspath(item)!r} resolves to {real}, outside the xacro's "
                             "folder, every --package-dir, --mesh-dir and known package; refused (name its folder "
                             "with --package-dir or --mesh-dir if it is meant to be read)")
        files.append(real)
    _packages_back(doc, found)
    root = doc.documentElement
    if root is None or root.tagName != "robot":
        raise XacroError(f"{source}: xacro: the expansion's root element is "
                         f"<{getattr(root, 'tagName', '?')}>, not <robot>")
    return XacroExpansion(source=source, text=doc.toprettyxml(indent="  "), files=tuple(dict.fromkeys(files)),
                          packages=found)


def _packages_back(doc: Any, found: Mapping[str, Path]) -> None:
    """Write a mesh path that ``$(find NAME)`` made absolute as ``package://NAME/...`` again."""
    if not found:
        return
    for mesh in doc.getElementsByTagName("mesh"):
        filename = mesh.getAttribute("filename")
        plain = filename.removeprefix("file://")
        for name, folder in found.items():
            prefix = f"{folder}{os.sep}"
            if plain.startswith(prefix):
                mesh.setAttribute("filename", f"package://{name}/{plain[len(prefix):]}")
                break


@dataclass(frozen=True)
class UrdfInput:
    """The URDF file to read for a robot description given by the user (see :func:`urdf_input`).

    Attributes
    ----------
    path
        The URDF file to read: the given file itself, or a temporary file holding
        its expansion (valid inside the ``with`` block).
    source
        The file the user gave.
    files
        Every file read for it (an output must be none of them).
    expansion
        The xacro expansion, or None for a plain URDF.
    """

    path: Path
    source: Path
    files: tuple[Path, ...]
    expansion: XacroExpansion | None = None


@contextlib.contextmanager
def urdf_input(path: str | os.PathLike[str], args: Mapping[str, str] | Iterable[str | tuple[str, str]] = (),
               package_dirs: Sequence[str | os.PathLike[str]] = (),
               mesh_dirs: Sequence[str | os.PathLike[str]] = ()) -> Iterator[UrdfInput]:
    """The URDF to read for ``path``: the file itself, or, for a xacro file, its expansion.

    The expansion is written to a private temporary folder, removed on the way
    out.  Inside the block, an :class:`~ffspace.errors.FFSpaceError` or a warning
    that names that temporary file names ``<path> (expanded)`` instead (line
    numbers are then those of the expansion).

    Parameters
    ----------
    path
        A URDF or xacro file.
    args, package_dirs, mesh_dirs
        As :func:`expand_xacro`; ``args`` given for a plain URDF are refused.

    Yields
    ------
    UrdfInput

    Raises
    ------
    XacroError
        As :func:`expand_xacro`, and for xacro arguments given with a plain URDF.
    """
    source = Path(path)
    mappings = _args_dict(args)
    if not is_xacro(source):
        if mappings:
            raise XacroError(f"{source}: --xacro-arg {next(iter(mappings))}: the file is not xacro (its name does "
                             "not end in .xacro)")
        yield UrdfInput(path=source, source=source, files=(source,))
        return
    expansion = expand_xacro(source, mappings, package_dirs, mesh_dirs)
    folder = Path(tempfile.mkdtemp(prefix="ffspace-xacro-"))
    name = source.name[: -len(".xacro")] or "robot"
    urdf = folder / (name if name.lower().endswith(".urdf") else f"{name}.urdf")
    shown = f"{source} (expanded)"
    try:
        urdf.write_text(expansion.text, encoding="utf-8")
        with _renamed(str(urdf), shown):
            yield UrdfInput(path=urdf, source=source, files=expansion.files, expansion=expansion)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


@contextlib.contextmanager
def _renamed(old: str, new: str) -> Iterator[None]:
    """Errors and warnings raised inside that name ``old`` name ``new``: the user never saw the temporary file."""
    pending: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                yield
            finally:
                pending = list(caught)
    except FFSpaceError as exc:
        exc.args = tuple(a.replace(old, new) if isinstance(a, str) else a for a in exc.args)
        if getattr(exc, "path", None) == old:
            exc.path = new  # type: ignore[attr-defined]
        raise
    finally:
        for item in pending:
            warnings.warn(str(item.message).replace(old, new), item.category, stacklevel=3)
