"""Which mesh files a URDF may name: the one policy of the viewer, the HTML export and ``mount``.

A URDF is often someone else's file, and ``ffspace play --html`` embeds every
mesh it names into a page meant to be shared; ``ffspace mount`` copies the
references into a new file.  So a mesh is used only when

* it lies inside an allowed root, after every symbolic link is resolved:
  the URDF's own folder tree, the folder of the package a ``package://NAME/``
  URI names (the rest of the URI may not climb out of it with ``..``), a
  folder holding a ROS ``package.xml`` (a robot description package such as
  example-robot-data, which ``ffspace mount`` points into), or a folder given
  explicitly (``--mesh-dir``);
* its name ends in a format the viewer draws (.stl, .obj, .dae); and
* its content parses as that format with trimesh and holds some geometry
  (a ``leak.obj`` that is really ``/etc/passwd`` does not).

Anything else is refused with a message naming the mesh and the reason; the
callers warn and draw (or write) a stand-in instead.
"""

from __future__ import annotations

import os
import posixpath
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ModelError

__all__ = ["MESH_FORMATS", "MeshRefused", "MeshPolicy"]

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
        Folders that hold packages (``<dir>/<NAME>`` is package ``NAME``), or
        are the package folder themselves; searched before ``ROS_PACKAGE_PATH``
        (whose folders hold packages), ``mesh_dirs`` and the URDF's folder
        and its ancestors.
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

    def __post_init__(self) -> None:
        self.urdf_path = Path(self.urdf_path)
        self._urdf_dir = self.urdf_path.absolute().parent
        self._roots = [self._urdf_dir.resolve()] + [Path(d).resolve() for d in self.mesh_dirs]

    def _package_folders(self, package: str) -> tuple[list[Path], str]:
        """Folders that may be package ``package``, and where they were looked for (for a message)."""
        def absolute(dirs) -> list[Path]:
            # normpath, not resolve(): "robots/.." must count as the folder it
            # names (its .name is "..", which matched no package before), while
            # symbolic links are judged later, against the folder found
            return [Path(os.path.normpath(os.path.abspath(d))) for d in dirs if str(d)]

        given = absolute(self.package_dirs)
        ros = absolute(d for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d)
        mesh = absolute(self.mesh_dirs)
        urdf_dir = Path(os.path.normpath(self._urdf_dir))
        out: list[Path] = []
        for folder in given + ros + mesh + [urdf_dir, *urdf_dir.parents]:
            if folder.name == package:
                out.append(folder)
            out.append(folder / package)
        # a --mesh-dir inside the package (its robots/ or meshes/ folder) names
        # the package too: the nearest enclosing folder of the package's name, if
        # it is a ROS package (package.xml), so that a URI cannot name any
        # ancestor of the folder the user allowed
        for folder in mesh:
            out += [a for a in folder.parents if a.name == package and (a / _PACKAGE_MARKER).is_file()][:1]
        found = [f for f in dict.fromkeys(out) if f.is_dir()]
        places = [
            f"--mesh-dir {' '.join(map(str, mesh))}" if mesh else "--mesh-dir (none given)",
            f"ROS_PACKAGE_PATH {os.pathsep.join(map(str, ros))}" if ros else "ROS_PACKAGE_PATH (unset)",
        ]
        if given:
            places.append(f"package folders {' '.join(map(str, given))}")
        places.append(f"the URDF's folder {urdf_dir} and its {len(urdf_dir.parents)} parent folders")
        return found, "; ".join(places)

    def _in_package(self, real: Path) -> bool:
        # The nearest folder holding package.xml, at or above the file.
        return any((folder / _PACKAGE_MARKER).is_file() for folder in real.parents)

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
            if not (any(_inside(real, root) for root in self._roots) or self._in_package(real)):
                raise MeshRefused(
                    f"{where}: resolves to {real}, outside the URDF's folder {self._roots[0]}, "
                    "every package and every --mesh-dir; refused"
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
        for folder in folders:
            candidate = folder / normal
            if candidate.is_file():
                real, root = candidate.resolve(), folder.resolve()
                if not _inside(real, root):
                    raise MeshRefused(f"{where}: {candidate} is a link to {real}, outside package "
                                      f"folder {root}; refused")
                return real
        if folders:
            seen = f"package folder(s) {', '.join(map(str, folders))} hold no {normal}"
        else:
            seen = f"looked for a folder named {package!r} at or in: {places}"
        reason = (f"not found: {seen}; give the folder that holds {package!r} (or the package "
                  f"folder itself) with --mesh-dir DIR, or add the folder that holds it to ROS_PACKAGE_PATH")
        raise MeshRefused(f"{where}: {reason}", shared_reason=reason)

    def _content_problem(self, real: Path) -> str | None:
        if real not in self._checked:
            self._checked[real] = _mesh_content_problem(real)
        return self._checked[real]


def _mesh_content_problem(path: Path) -> str | None:
    """Why ``path`` is not a mesh of the format its suffix names, or None."""
    import logging

    import trimesh

    file_type = path.suffix.lower().lstrip(".")
    # trimesh logs parse trouble on its own logger; the caller's message says it
    logger = logging.getLogger("trimesh")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        with open(path, "rb") as stream:
            loaded = trimesh.load(stream, file_type=file_type, force="scene", process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh's loaders raise anything
        return f"does not parse as {file_type.upper()} ({type(exc).__name__})"
    finally:
        logger.setLevel(level)
    geometry = getattr(loaded, "geometry", {}) or {}
    vertices = sum(len(getattr(g, "vertices", ())) for g in geometry.values())
    if vertices == 0:
        return f"holds no {file_type.upper()} geometry"
    return None

