"""Which mesh files a URDF may name: the one policy of the viewer, the HTML export and ``mount``.

A URDF is often someone else's file, and ``ffspace play --html`` embeds every
mesh it names into a page meant to be shared; ``ffspace mount`` copies the
references into a new file.  So a mesh is used only when

* it lies inside an allowed root, judged after every symbolic link is
  resolved (of the file and of the root):

  - the URDF's own folder tree;
  - a folder given explicitly with ``--mesh-dir`` (its tree);
  - a package folder the user named: ``--package-dir NAME=PATH`` (or
    ``--package-dir PATH``, a package folder named by its ``package.xml`` or
    its folder name, or a folder holding package folders),
    ``ROS_PACKAGE_PATH`` (folders that are or hold packages) and
    ``AMENT_PREFIX_PATH`` (prefixes whose ``share/NAME`` are packages);
  - the URDF's own package: the nearest folder at or above the URDF that
    holds a ``package.xml``;
  - a ROS package installed in this Python environment
    (``<prefix>/share/NAME`` with a ``package.xml``, as example-robot-data
    installs under ``cmeel.prefix``);

  ``package://NAME/rest`` is looked up only in those package folders (never by
  a search up the URDF's folder tree), and ``rest`` may not climb out of the
  folder found, through ``..`` or through a link;
* its name ends in a format the viewer draws (.stl, .obj, .dae); and
* its content parses as that format with trimesh and holds some geometry
  (a ``leak.obj`` that is really ``/etc/passwd`` does not).

Anything else is refused with a message naming the mesh and the reason; the
callers warn and draw (or write) a stand-in instead.
"""

from __future__ import annotations

import functools
import os
import posixpath
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ModelError

__all__ = ["MESH_FORMATS", "MeshRefused", "MeshPolicy", "parse_package_dir"]

#: Mesh formats (file suffixes) that the viewer can draw.
MESH_FORMATS: tuple[str, ...] = (".dae", ".obj", ".stl")

# A ROS package root is marked by this file (example-robot-data has one).
_PACKAGE_MARKER = "package.xml"


class MeshRefused(ModelError):
    """A URDF mesh reference that the mesh policy does not allow (or that is not there).

    Parameters
    ----------
    message
        The whole message: URDF, mesh and reason.
    shared_reason
        For a refusal that every mesh of one cause shares (a package not found),
        that reason without the mesh's name, so callers can warn once for all
        of them; None otherwise.
    """

    def __init__(self, message: str, shared_reason: str | None = None) -> None:
        super().__init__(message)
        self.shared_reason = shared_reason


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


@dataclass
class MeshPolicy:
    """The allowed mesh files of one URDF file.

    Parameters
    ----------
    urdf_path
        The URDF file whose ``<mesh filename=...>`` attributes are resolved.
    package_dirs
        Package folders the user names: ``"NAME=PATH"`` (package ``NAME`` is
        ``PATH``), or ``PATH`` alone (a package folder, named by its
        ``package.xml`` or its folder name, or a folder holding package
        folders).  Looked at first; then ``ROS_PACKAGE_PATH``,
        ``AMENT_PREFIX_PATH``, ``mesh_dirs``, the URDF's own package and the
        packages installed in this Python environment.
    mesh_dirs
        Further folders whose trees are allowed (``--mesh-dir``).  Each also
        resolves ``package://NAME/...`` when it is the package folder ``NAME``,
        holds it, or lies inside it (``.../NAME/robots``) and ``NAME`` holds a
        ROS ``package.xml``.
    check_content
        Whether :meth:`resolve` parses the file (with trimesh) to check that it
        is the mesh format its name claims.
    """

    urdf_path: Path
    package_dirs: Sequence[str | os.PathLike[str]] = ()
    mesh_dirs: Sequence[str | os.PathLike[str]] = ()
    check_content: bool = True
    _checked: dict[Path, str | None] = field(default_factory=dict, repr=False)
    _loaded: dict[Path, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.urdf_path = Path(self.urdf_path)
        self._urdf_dir = self.urdf_path.absolute().parent
        self._named, self._holders = _parse_package_dirs(self.package_dirs)
        urdf_dir = _real_folder(self._urdf_dir, f"{self.urdf_path}: the URDF's folder")
        own = _own_package(urdf_dir)
        self._own = own
        installed = _installed_package_roots()
        self._roots = ([urdf_dir] + [_real_folder(d, "--mesh-dir") for d in self.mesh_dirs]
                       + [_real_folder(p, f"--package-dir {name}=") for name, p in self._named]
                       + [_real_folder(p, "--package-dir") for p in self._holders]
                       + ([own[1]] if own else []) + installed)

    def allows(self, real: Path) -> bool:
        """Whether a file (its real path) lies inside one of this policy's allowed roots.

        Parameters
        ----------
        real
            The file, symbolic links resolved.

        Returns
        -------
        bool
        """
        return any(_inside(real, root) for root in self._roots)

    def _package_folders(self, package: str) -> tuple[list[tuple[Path, Path]], str]:
        """(package folder, root it must stay in) pairs for ``package``, and where they were looked for."""
        def absolute(dirs) -> list[Path]:
            # normpath, not resolve(): "robots/.." must count as the folder it names (its .name is
            # "..", which matched no package before); links are judged against the root named
            return [Path(os.path.normpath(os.path.abspath(d))) for d in dirs if str(d)]

        ros = absolute(d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d)
        ament = absolute(d for d in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if d)
        mesh = absolute(self.mesh_dirs)
        out: list[tuple[Path, Path]] = [(p, p) for name, p in self._named if name == package]
        for folder in absolute(self._holders) + ros + mesh:
            if folder.name == package or _package_name(folder) == package:
                out.append((folder, folder))
            out.append((folder / package, folder))
        out += [(prefix / "share" / package, prefix) for prefix in ament]
        # a --mesh-dir inside the package (its robots/ or meshes/ folder) names the package too:
        # the nearest enclosing folder of the package's name, if it is a ROS package (package.xml)
        for folder in mesh:
            out += [(a, a) for a in folder.parents if a.name == package and (a / _PACKAGE_MARKER).is_file()][:1]
        if self._own is not None and package in (self._own[0], self._own[1].name):
            out.append((self._own[1], self._own[1]))
        out += [(folder, folder) for folder in _installed_package_roots() if folder.name == package]
        found = [(f, r) for f, r in dict.fromkeys(out) if f.is_dir()]
        places = [
            f"--package-dir {' '.join(f'{n}={p}' for n, p in self._named) or '(none given)'}",
            f"--mesh-dir {' '.join(map(str, mesh))}" if mesh else "--mesh-dir (none given)",
            f"ROS_PACKAGE_PATH {os.pathsep.join(map(str, ros))}" if ros else "ROS_PACKAGE_PATH (unset)",
            f"AMENT_PREFIX_PATH {os.pathsep.join(map(str, ament))}" if ament else "AMENT_PREFIX_PATH (unset)",
            (f"the URDF's own package {self._own[0]!r} ({self._own[1]})" if self._own
             else "the URDF's own package (none: no package.xml at or above its folder)"),
            "the ROS packages installed in this Python environment",
        ]
        return found, "; ".join(places)

    def package_folder(self, package: str) -> Path:
        """The folder of ROS package ``package``, found where ``package://`` looks (xacro's ``$(find NAME)``).

        The same places, in the same order, as :meth:`resolve` looks for a ``package://NAME/``
        mesh; never a search up a folder tree.  A folder reached through a symbolic link must
        still lie inside the folder it was found in.

        Parameters
        ----------
        package
            The package name.

        Returns
        -------
        pathlib.Path
            The package folder, symbolic links resolved.

        Raises
        ------
        MeshRefused
            If no such folder is found (the message says where it was looked for), the
            name is not a package name, or the folder found leads outside its root.
        """
        if not package or package in (".", "..") or "/" in package or "\\" in package:
            raise MeshRefused(f"{self.urdf_path}: $(find {package}): not a package name")
        folders, places = self._package_folders(package)
        if not folders:
            raise MeshRefused(f"{self.urdf_path}: $(find {package}): package {package!r} not found (looked at or in: "
                              f"{places}); name its folder with --package-dir {package}=PATH")
        folder, root = folders[0]
        real, limit = folder.resolve(), root.resolve()
        if not _inside(real, limit):
            raise MeshRefused(f"{self.urdf_path}: $(find {package}): {folder} resolves to {real}, outside {limit}, "
                              "the folder it was found in (through a link); refused")
        return real

    def resolve(self, filename: str) -> Path:
        """The file a ``<mesh filename=...>`` names, if the policy allows it.

        Parameters
        ----------
        filename
            The attribute as written in the URDF.

        Returns
        -------
        pathlib.Path
            The file (its real path, symbolic links resolved).

        Raises
        ------
        MeshRefused
            If the file is not found, lies outside every allowed root, has a
            format the viewer cannot draw, or does not parse as its format;
            the message names the URDF, the mesh and the reason.
        """
        where = f"{self.urdf_path}: mesh {filename!r}"
        if filename.startswith("package://"):
            real = self._resolve_package(where, filename)
        else:
            if filename.startswith("file://"):
                path = Path(filename[len("file://"):])
            elif "://" in filename:
                raise MeshRefused(f"{where}: unsupported URI scheme (use a path or package://)")
            else:
                path = Path(filename)
            target = path if path.is_absolute() else self._urdf_dir / path
            if not target.is_file():
                raise MeshRefused(f"{where}: not found (looked at {target})")
            real = target.resolve()
            if not self.allows(real):
                raise MeshRefused(
                    f"{where}: resolves to {real}, outside the URDF's folder {self._roots[0]}, every "
                    "--mesh-dir, every --package-dir and every known package; refused (name its folder "
                    "with --mesh-dir if it is meant to be used)"
                )
        if real.suffix.lower() not in MESH_FORMATS:
            raise MeshRefused(f"{where}: has a format meshcat cannot draw "
                              f"({real.suffix or 'no suffix'}; valid: {', '.join(MESH_FORMATS)})")
        if self.check_content:
            problem = self._content_problem(real)
            if problem is not None:
                raise MeshRefused(f"{where}: {real} {problem}; refused")
        return real

    def _resolve_package(self, where: str, filename: str) -> Path:
        package, _, rest = filename[len("package://"):].partition("/")
        normal = posixpath.normpath(rest) if rest else ""
        if (not package or package in (".", "..") or not rest or normal.startswith("..")
                or posixpath.isabs(rest) or "\\" in package):
            raise MeshRefused(f"{where}: the path climbs out of package {package!r} "
                              "(or names no file in it); refused")
        folders, places = self._package_folders(package)
        for folder, root in folders:
            candidate = folder / normal
            if candidate.is_file():
                real, limit = candidate.resolve(), root.resolve()
                if not _inside(real, limit):
                    raise MeshRefused(f"{where}: {candidate} resolves to {real}, outside {limit}, the folder "
                                      "it was found in (through a link); refused")
                return real
        if folders:
            seen = f"package folder(s) {', '.join(str(f) for f, _ in folders)} hold no {normal}"
        else:
            seen = f"looked for a folder named {package!r} at or in: {places}"
        reason = (f"not found: {seen}; name the package folder with --package-dir {package}=PATH "
                  "(or --mesh-dir DIR), or add the folder that holds it to ROS_PACKAGE_PATH")
        raise MeshRefused(f"{where}: {reason}", shared_reason=reason)

    def _content_problem(self, real: Path) -> str | None:
        if real not in self._checked:
            self._checked[real], loaded = _mesh_content_problem(real)
            if loaded is not None:
                self._loaded[real] = loaded
        return self._checked[real]

    def triangles(self, real: Path) -> tuple[np.ndarray, np.ndarray]:
        """The triangles of a mesh file :meth:`resolve` returned, node placements applied.

        The file is parsed once per policy: the content check's parse is reused.

        Parameters
        ----------
        real
            A path :meth:`resolve` returned.

        Returns
        -------
        vertices : numpy.ndarray
            Shape ``(n, 3)``, in the file's units.
        faces : numpy.ndarray
            Shape ``(m, 3)``, vertex indices.

        Raises
        ------
        MeshRefused
            If the file does not parse or holds no triangles.
        """
        if real not in self._loaded:
            problem, loaded = _mesh_content_problem(real)
            if problem is not None or loaded is None:
                raise MeshRefused(f"{self.urdf_path}: mesh {str(real)!r} {problem}")
            self._loaded[real] = loaded
        vertices, faces = self._loaded[real]
        if len(faces) == 0:
            raise MeshRefused(f"{self.urdf_path}: mesh {str(real)!r} holds no triangles")
        return vertices, faces


def _real_folder(path: str | os.PathLike[str], option: str) -> Path:
    """``path`` with every symbolic link resolved; a link loop is a one-line error naming ``option``.

    ``Path.resolve`` raises RuntimeError on a loop (``ln -s loop loop``) before Python 3.13 and
    OSError (ELOOP) after; either would end the command in a traceback.
    """
    try:
        return Path(path).resolve()
    except (RuntimeError, OSError) as exc:
        import errno

        loop = isinstance(exc, RuntimeError) or getattr(exc, "errno", None) == errno.ELOOP
        why = "is a symbolic link loop (a link that leads back to itself)" if loop else \
            f"cannot be followed ({getattr(exc, 'strerror', None) or exc})"
        sep = "" if option.endswith("=") else " "
        raise ModelError(f"{option}{sep}{os.fspath(path)}: {why}; name a real folder") from None


def _parse_package_dirs(dirs: Sequence[str | os.PathLike[str]]) -> tuple[list[tuple[str, Path]], list[Path]]:
    """``NAME=PATH`` entries as (name, folder), and plain folders (a package, or a folder of packages)."""
    named: list[tuple[str, Path]] = []
    holders: list[Path] = []
    for entry in dirs:
        text = os.fspath(entry)
        name, eq, folder = text.partition("=")
        if eq and name and "/" not in name and os.sep not in name:
            named.append((name, Path(os.path.normpath(os.path.abspath(folder)))))
        elif text:
            holders.append(Path(text))
    return named, holders


def parse_package_dir(text: str) -> str:
    """Check one ``--package-dir`` value (``NAME=PATH`` or ``PATH``): the folder must exist.

    Parameters
    ----------
    text
        The option's value.

    Returns
    -------
    str
        ``text``.

    Raises
    ------
    ModelError
        If the folder does not exist, or ``NAME`` is empty.
    """
    name, eq, folder = text.partition("=")
    if eq and not name:
        raise ModelError(f"--package-dir {text!r}: the package name before '=' is empty (NAME=PATH)")
    if not Path(folder if eq else text).is_dir():
        raise ModelError(f"--package-dir {text!r}: {folder if eq else text} is not a folder (NAME=PATH)")
    return text


def _package_name(folder: Path) -> str | None:
    """The ``<name>`` in a folder's ``package.xml``, if it has one that says."""
    marker = folder / _PACKAGE_MARKER
    try:
        if not marker.is_file() or marker.stat().st_size > 1_000_000:
            return None
        import xml.etree.ElementTree as ET

        name = ET.parse(marker).getroot().findtext("name")
    except (OSError, ET.ParseError):
        return None
    return name.strip() if name and name.strip() else None


def _own_package(folder: Path) -> tuple[str, Path] | None:
    """The package a URDF's folder lies in: (name, root), the nearest package.xml at or above it."""
    for candidate in (folder, *folder.parents):
        if (candidate / _PACKAGE_MARKER).is_file():
            return (_package_name(candidate) or candidate.name), candidate
    return None


@functools.lru_cache(maxsize=1)
def _installed_package_roots() -> list[Path]:
    """ROS packages installed in this Python environment: ``share/NAME`` folders with a package.xml."""
    import site
    import sys

    prefixes = [Path(sys.prefix)]
    for packages in {*site.getsitepackages(), site.getusersitepackages()}:
        prefixes.append(Path(packages) / "cmeel.prefix")
    roots = []
    for prefix in prefixes:
        share = prefix / "share"
        try:
            roots += [d.resolve() for d in share.iterdir() if (d / _PACKAGE_MARKER).is_file()]
        except OSError:
            continue
    return roots


def _collada_triangles(stream: object) -> tuple[np.ndarray, np.ndarray]:
    """A COLLADA file's triangles, node placements applied, as trimesh's COLLADA reader gives them.

    trimesh's own loading of the same data builds a ``Trimesh`` per piece and merges its
    vertices (it drops ``process=False`` on the way), a third of the time for nothing here.
    """
    from trimesh.exchange.dae import load_collada

    loaded = load_collada(stream)
    pieces = []
    for entry in loaded.get("graph", []):
        piece = loaded["geometry"].get(entry.get("geometry"))
        if piece is None:
            continue
        matrix = np.asarray(entry.get("matrix", np.eye(4)), dtype=float)
        vertices = np.asarray(piece["vertices"], dtype=float).reshape(-1, 3)
        faces = np.asarray(piece["faces"], dtype=np.int64).reshape(-1, 3)
        if np.linalg.det(matrix[:3, :3]) < 0:
            faces = faces[:, ::-1]  # a mirroring placement: keep the faces' outward side, as trimesh does
        pieces.append((vertices @ matrix[:3, :3].T + matrix[:3, 3], faces))
    return _concatenated(pieces)


def _concatenated(pieces: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    offsets = np.cumsum([0] + [len(v) for v, _ in pieces])
    vertices = np.concatenate([v for v, _ in pieces]) if pieces else np.zeros((0, 3))
    faces = np.concatenate([f + o for (_, f), o in zip(pieces, offsets)]) if pieces else np.zeros((0, 3), np.int64)
    return vertices, faces


def _mesh_content_problem(path: Path) -> tuple[str | None, tuple[np.ndarray, np.ndarray] | None]:
    """Why ``path`` is not a mesh of the format its suffix names (or None), and its triangles."""
    import logging

    import trimesh

    file_type = path.suffix.lower().lstrip(".")
    # trimesh logs parse trouble on its own logger; the caller's message says it
    logger = logging.getLogger("trimesh")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        with open(path, "rb") as stream:
            if file_type == "dae":
                triangles = _collada_triangles(stream)
            else:
                loaded = trimesh.load_scene(stream, file_type=file_type, process=False)
                # each piece at its placement in the file (an OBJ or STL has one, unplaced)
                # (a piece with points but no faces still counts as geometry, as it always has)
                triangles = _concatenated([
                    (np.asarray(getattr(g, "vertices"), dtype=float),
                     np.asarray(getattr(g, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3))
                    for g in (loaded.dump() if loaded.geometry else []) if len(getattr(g, "vertices", ())) > 0
                ])
    except Exception as exc:  # noqa: BLE001 - trimesh's loaders raise anything
        return f"does not parse as {file_type.upper()} ({type(exc).__name__})", None
    finally:
        logger.setLevel(level)
    if len(triangles[0]) == 0:
        return f"holds no {file_type.upper()} geometry", None
    return None, triangles
