"""A mesh file as a compact meshcat geometry: simplified to a triangle budget, quantised.

A URDF's meshes are often CAD exports (the UR5's are 1-2 MB of COLLADA text
each, 96 000 triangles for the arm) while a playback page shows each link at a
few hundred pixels.  :func:`lean_mesh` turns a mesh's triangles into a
:class:`LeanMesh`:

1. vertices closer than 1/500 of the mesh's size are merged (a vertex
   clustering that welds the file's split vertices and removes slivers that
   would stall the next step);
2. the quadric-error decimation of ``fast-simplification`` (the library
   ``trimesh.simplify_quadric_decimation`` calls) reduces the mesh to the
   budget, when it has more triangles;
3. each face corner gets the area-weighted mean normal of the faces round its
   vertex that meet its face at less than :data:`CREASE_DEG`, and a vertex is
   split where its corners' normals differ: edges stay sharp, curved surfaces
   smooth;
4. positions are stored as 16-bit integers over the mesh's bounding box (a
   step of 1/65 535 of its largest side) and normals as 8-bit integers, both
   as normalised three.js attributes; the box's offset and scale go into the
   node's transform (:attr:`LeanMesh.mesh_T_stored`).

The result is a three.js ``BufferGeometry`` that meshcat's viewer draws as
any other; the triangles it keeps are those of the file, only fewer.
"""

from __future__ import annotations

import uuid as uuid_module
from dataclasses import dataclass, field

import numpy as np
import umsgpack

__all__ = ["DEFAULT_MESH_BUDGET", "CREASE_DEG", "LeanMesh", "lean_mesh", "simplify"]

#: Triangles a link's meshes are simplified to by default (per link, shared among its meshes).
DEFAULT_MESH_BUDGET = 5000

#: Faces meeting at a larger angle (degrees) are drawn with a sharp edge between them.
CREASE_DEG = 35.0

# The grid that merges nearby vertices before the decimation, as a fraction of the mesh's size.
_WELD_FRACTION = 1.0 / 500.0

# msgpack extension codes of meshcat's viewer (msgpack-lite's typed arrays).
_EXT_INT8, _EXT_INT16, _EXT_UINT16, _EXT_UINT32 = 0x11, 0x13, 0x14, 0x16


def _weld(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Merge the vertices in each grid cell of side ``cell`` (at their mean); drop the faces that collapse."""
    keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    span = keys.max(axis=0) + 1
    flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
    _, inverse = np.unique(flat, return_inverse=True)
    inverse = inverse.ravel()
    count = np.bincount(inverse)
    merged = np.column_stack([np.bincount(inverse, weights=vertices[:, i]) for i in range(3)]) / count[:, None]
    new_faces = inverse[faces]
    keep = ((new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2])
            & (new_faces[:, 0] != new_faces[:, 2]))
    new_faces = new_faces[keep]
    # the same triangle twice (both sides of a thin wall collapsed onto each other) once
    ordered = np.sort(new_faces, axis=1)
    n = np.int64(len(merged))
    if n < 2_000_000:  # n**3 fits in an int64: one key per triangle, much faster than rows
        _, first = np.unique((ordered[:, 0] * n + ordered[:, 1]) * n + ordered[:, 2], return_index=True)
    else:
        _, first = np.unique(ordered, axis=0, return_index=True)
    return merged, new_faces[np.sort(first)]


def simplify(vertices: np.ndarray, faces: np.ndarray, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """A mesh's triangles welded and reduced to at most about ``budget`` triangles.

    Parameters
    ----------
    vertices
        Shape ``(n, 3)``.
    faces
        Shape ``(m, 3)``, indices into ``vertices``.
    budget
        Most triangles wanted, >= 1.  The decimation may stop a little above
        it on meshes it cannot reduce further without folding triangles over.

    Returns
    -------
    vertices, faces : numpy.ndarray
        The simplified mesh (unused vertices dropped).
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    size = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0))) if len(vertices) else 0.0
    if size <= 0.0 or len(faces) == 0:
        return vertices[:0], faces[:0]
    vertices, faces = _weld(vertices, faces, size * _WELD_FRACTION)
    if len(faces) > budget:
        import fast_simplification

        vertices, faces = fast_simplification.simplify(vertices, faces, target_count=max(int(budget), 1))
        vertices = np.asarray(vertices, dtype=float)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    used, faces = np.unique(faces, return_inverse=True)
    return vertices[used], faces.reshape(-1, 3)


def _corner_normals(vertices: np.ndarray, faces: np.ndarray, crease_deg: float) -> np.ndarray:
    """A unit normal per face corner, ``(m, 3, 3)``.

    Each is the area-weighted mean of the normals of the faces round the corner's vertex that
    meet the corner's face at less than ``crease_deg``: smooth inside a patch, sharp at a crease.
    """
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    unit = cross / np.where(area2 > 0, area2, 1.0)[:, None]
    corner_vertex = faces.ravel()
    corner_face = np.repeat(np.arange(len(faces)), 3)
    order = np.argsort(corner_vertex, kind="stable")
    by_vertex = corner_vertex[order]
    starts = np.flatnonzero(np.r_[True, by_vertex[1:] != by_vertex[:-1]])
    counts = np.diff(np.r_[starts, len(by_vertex)])
    group = np.repeat(np.arange(len(starts)), counts)
    # every (corner, other corner at the same vertex) pair: sum of valence^2, a few dozen per vertex
    size = counts[group]
    i = np.repeat(np.arange(len(by_vertex)), size)
    j = starts[group[i]] + (np.arange(len(i)) - np.repeat(np.cumsum(size) - size, size))
    fi, fj = corner_face[order][i], corner_face[order][j]
    smooth = np.einsum("ij,ij->i", unit[fi], unit[fj]) >= np.cos(np.radians(crease_deg))
    # the cross product is the normal times twice the area: summed, an area-weighted mean
    summed = np.column_stack([np.bincount(i[smooth], weights=cross[fj[smooth], k], minlength=len(by_vertex))
                              for k in range(3)])
    normals = np.empty_like(summed)
    normals[order] = summed
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.where(length > 0, length, 1.0), unit[corner_face])
    return normals.reshape(-1, 3, 3)


def _shade(vertices: np.ndarray, faces: np.ndarray, crease_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices split along the creases: (vertices, faces, int8 normals); a vertex and a normal make one."""
    corner = np.rint(_corner_normals(vertices, faces, crease_deg).reshape(-1, 3) * 127.0).astype(np.int64)
    # one vertex per (position, 8-bit normal): the normals a viewer would tell apart
    packed = (faces.ravel() << 24) | ((corner[:, 0] + 128) << 16) | ((corner[:, 1] + 128) << 8) | (corner[:, 2] + 128)
    unique, first, inverse = np.unique(packed, return_index=True, return_inverse=True)
    new_faces = inverse.reshape(-1, 3)
    return vertices[faces.ravel()[first]], new_faces, corner[first].astype(np.int8)


@dataclass(eq=False)
class LeanMesh:
    """A quantised triangle mesh, lowered as a three.js ``BufferGeometry``.

    It is a meshcat geometry (``vis.set_object(mesh, material)``): it has the
    ``uuid``, ``intrinsic_transform`` and ``lower_in_object`` that meshcat's
    ``Mesh`` asks of one, without importing meshcat here (the command line
    reads :data:`DEFAULT_MESH_BUDGET` from this module at start-up).

    Attributes
    ----------
    positions
        ``(n, 3)`` int16: vertex positions over the bounding box, -32767..32767.
    normals
        ``(n, 3)`` int8: unit normals times 127.
    faces
        ``(m, 3)`` uint16 or uint32 vertex indices.
    mesh_T_stored
        4x4 transform from the stored integer coordinates (read by the viewer
        as -1..1) to the mesh file's coordinates.
    source_triangles
        How many triangles the file had.
    uuid
        The three.js uuid: objects that share the mesh name it.
    """

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    mesh_T_stored: np.ndarray
    source_triangles: int
    uuid: str = field(default_factory=lambda: str(uuid_module.uuid1()))

    def intrinsic_transform(self) -> np.ndarray:
        """The transform meshcat puts on an object of this geometry: none."""
        return np.eye(4)

    def lower_in_object(self, object_data: dict) -> str:
        """Add the geometry to a lowered meshcat object; its uuid."""
        object_data.setdefault("geometries", []).append(self.lower(object_data))
        return self.uuid

    @property
    def n_triangles(self) -> int:
        """Triangles drawn."""
        return len(self.faces)

    def vertices(self) -> np.ndarray:
        """Vertex positions in the mesh file's coordinates, ``(n, 3)`` (as the viewer computes them)."""
        unit = self.positions.astype(float) / 32767.0
        return unit @ self.mesh_T_stored[:3, :3].T + self.mesh_T_stored[:3, 3]

    def lower(self, object_data: object = None) -> dict:
        """The three.js JSON of the geometry (typed arrays as meshcat's msgpack extensions)."""
        index_ext = _EXT_UINT16 if self.faces.dtype == np.uint16 else _EXT_UINT32
        return {
            "uuid": self.uuid,
            "type": "BufferGeometry",
            "data": {
                "attributes": {
                    "position": {"itemSize": 3, "type": "Int16Array", "normalized": True,
                                 "array": umsgpack.Ext(_EXT_INT16, self.positions.tobytes())},
                    "normal": {"itemSize": 3, "type": "Int8Array", "normalized": True,
                               "array": umsgpack.Ext(_EXT_INT8, self.normals.tobytes())},
                },
                "index": {"itemSize": 1, "type": "Uint16Array" if index_ext == _EXT_UINT16 else "Uint32Array",
                          "array": umsgpack.Ext(index_ext, self.faces.tobytes())},
            },
        }


def lean_mesh(vertices: np.ndarray, faces: np.ndarray, budget: int, crease_deg: float = CREASE_DEG) -> LeanMesh:
    """Simplify, shade and quantise a mesh (see the module's description).

    Parameters
    ----------
    vertices
        Shape ``(n, 3)``, the mesh file's coordinates.
    faces
        Shape ``(m, 3)`` vertex indices.
    budget
        Most triangles kept (see :func:`simplify`).
    crease_deg
        Faces meeting at more than this angle get a sharp edge.

    Returns
    -------
    LeanMesh

    Raises
    ------
    ValueError
        If the mesh has no triangle of non-zero size.
    """
    source_triangles = len(faces)
    v, f = simplify(vertices, faces, budget)
    if len(f) == 0:
        raise ValueError("the mesh has no triangle of non-zero size")
    v, f, normals = _shade(v, f, crease_deg)
    lower, upper = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lower + upper)
    half = max(0.5 * float((upper - lower).max()), 1e-12)
    # one scale for all three axes keeps the normals valid as they are
    positions = np.clip(np.rint((v - centre) / half * 32767.0), -32767, 32767).astype(np.int16)
    index_type = np.uint16 if len(v) <= np.iinfo(np.uint16).max else np.uint32
    mesh_T_stored = np.eye(4)
    mesh_T_stored[:3, :3] *= half
    mesh_T_stored[:3, 3] = centre
    return LeanMesh(positions=np.ascontiguousarray(positions), normals=np.ascontiguousarray(normals),
                    faces=np.ascontiguousarray(f.astype(index_type)), mesh_T_stored=mesh_T_stored,
                    source_triangles=source_triangles)
