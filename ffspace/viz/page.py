"""The offline playback page: meshcat commands recorded in-process and written as one HTML file.

meshcat's own route to a static page starts a server, sends it every command
over ZMQ and asks it for the page.  :class:`PageRecorder` is a meshcat
window that keeps the commands instead, with the server's rules (the last
object, transform and animation of each path count; properties add up), so
``meshcat.Visualizer(window=PageRecorder())`` draws a scene with no process
and no socket, and :meth:`PageRecorder.html` writes the page the server would
have written, in the same command format, with two savings:

* a geometry that several objects use (one mesh file on several visuals) is
  stored with the first object only; the later ones name it by its uuid, and a
  few lines of script in the page hand the viewer the geometry it already has;
* nothing else: the viewer's JavaScript (meshcat's ``main.min.js``) is
  embedded as it is, so the page plays offline.
"""

from __future__ import annotations

import base64
import os
from typing import Any

import umsgpack

__all__ = ["PageRecorder", "SHARED_GEOMETRY_TYPE"]

#: The geometry type that stands for "the geometry with this uuid, sent before".
SHARED_GEOMETRY_TYPE = "_ffspace_shared"

# three.js's ObjectLoader gives each parse its own geometry table; this keeps one for the page, so an
# object can name a geometry an earlier object carried.  meshcat's loader hands every geometry that is
# not one of its mesh files to THREE.ObjectLoader.prototype.parseGeometries, looked up at each call.
_SHARED_GEOMETRY_SCRIPT = """<script>
(function () {
  var proto = MeshCat.THREE.ObjectLoader.prototype, parse = proto.parseGeometries, known = {};
  proto.parseGeometries = function (json, shapes) {
    var all = json || [];
    var out = parse.call(this, all.filter(function (g) { return g.type !== "%(type)s"; }), shapes);
    for (var id in out) { known[id] = out[id]; }
    all.forEach(function (g) { if (g.type === "%(type)s") { out[g.uuid] = known[g.uuid]; } });
    return out;
  };
})();
</script>""" % {"type": SHARED_GEOMETRY_TYPE}

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset=utf-8><title>MeshCat</title></head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
{shared_script}
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
</script>
<style>
body {{margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style>
<script id="embedded-json"></script>
</body>
</html>
"""


def _command_script(data: bytes) -> str:
    # meshcat's server writes each command so (meshcat.servers.zmqserver.create_command)
    return (f'\nfetch("data:application/octet-binary;base64,{base64.b64encode(data).decode("ascii")}")\n'
            "    .then(res => res.arrayBuffer())\n"
            "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));\n")


class _Node:
    __slots__ = ("children", "object", "properties", "transform", "animation")

    def __init__(self) -> None:
        self.children: dict[str, _Node] = {}
        self.object: dict | None = None
        self.properties: list[dict] = []
        self.transform: dict | None = None
        self.animation: dict | None = None

    def find(self, parts: list[str]) -> _Node:
        node = self
        for part in parts:
            node = node.children.setdefault(part, _Node())
        return node

    def walk(self) -> Any:
        yield self
        for child in self.children.values():
            yield from child.walk()


class PageRecorder:
    """A meshcat window that records the scene for an offline page (see the module's description).

    Pass it as ``meshcat.Visualizer(window=PageRecorder())``; only drawing
    commands are accepted (no server, so no ``url`` or ``wait``).
    """

    def __init__(self) -> None:
        self._tree = _Node()

    def send(self, command: Any) -> None:
        """Record one meshcat command (``SetObject``, ``SetTransform``, ``SetProperty``, ``Delete``, ...).

        Parameters
        ----------
        command
            Anything with a ``lower()`` that gives meshcat's command dictionary.
        """
        data = command.lower()
        parts = [p for p in data.get("path", "").split("/") if p]
        kind = data["type"]
        if kind == "delete":
            if parts:
                parent = self._tree.find(parts[:-1])
                parent.children.pop(parts[-1], None)
            else:
                self._tree = _Node()
            return
        node = self._tree.find(parts)
        if kind == "set_object":
            node.object, node.properties = data, []
        elif kind == "set_transform":
            node.transform = data
        elif kind == "set_property":
            node.properties.append(data)
        elif kind == "set_animation":
            node.animation = data
        else:
            raise ValueError(f"a playback page cannot hold a {kind!r} command")

    def commands(self) -> list[dict]:
        """The commands of the page, in the order it runs them (a shared geometry only the first time)."""
        out: list[dict] = []
        seen: set[str] = set()
        for node in self._tree.walk():
            if node.object is not None:
                out.append(_share_geometries(node.object, seen))
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def html(self) -> str:
        """The page: meshcat's viewer, the geometry-sharing script and every command.

        Returns
        -------
        str
        """
        import meshcat

        commands = self.commands()
        shared = any(g.get("type") == SHARED_GEOMETRY_TYPE for c in commands
                     for g in c.get("object", {}).get("geometries", ()))
        viewer = os.path.join(os.path.dirname(meshcat.__file__), "viewer", "dist", "main.min.js")
        with open(viewer, encoding="utf-8") as stream:
            viewer_js = stream.read()
        return _PAGE.format(viewer_js=viewer_js, shared_script=_SHARED_GEOMETRY_SCRIPT if shared else "",
                            commands="".join(_command_script(umsgpack.packb(c)) for c in commands))


def _share_geometries(command: dict, seen: set[str]) -> dict:
    """``command`` with each geometry sent before replaced by a reference to it."""
    obj = command.get("object")
    if not isinstance(obj, dict) or not obj.get("geometries"):
        return command
    geometries = obj["geometries"]
    replaced = []
    for geometry in geometries:
        uuid = geometry.get("uuid")
        # only three.js's own geometries: meshcat parses its mesh files (format dae/stl/obj) itself
        if uuid in seen and geometry.get("type") == "BufferGeometry":
            replaced.append({"uuid": uuid, "type": SHARED_GEOMETRY_TYPE})
        else:
            replaced.append(geometry)
            if geometry.get("type") == "BufferGeometry":
                seen.add(uuid)
    return {**command, "object": {**obj, "geometries": replaced}}
