"""ffspace.viz: matplotlib figures and meshcat playback.

``ffspace.viz.plots``     the paper's figures (matplotlib)
``ffspace.viz.scene``     a servicer's URDF visual geometry as meshcat objects
``ffspace.viz.lean_mesh`` a mesh file simplified and quantised for a light page
``ffspace.viz.playback``  the meshcat animation, a live viewer and offline HTML
``ffspace.viz.mcap``      the motion as an MCAP file with Foxglove schemas (``ffspace export``)
``ffspace.viz.page``      the offline page, recorded without a meshcat server
``ffspace.viz.notebook``  that page shown inline in a Jupyter notebook

The playback names are importable from here; they are loaded on first use so
that ``import ffspace.viz.plots`` does not pay for importing meshcat.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "animate",
    "build_robot_scene",
    "export_html",
    "inline_page",
    "play_live",
    "populate",
    "show_inline",
]

_LAZY = {
    "animate": "playback",
    "export_html": "playback",
    "play_live": "playback",
    "populate": "playback",
    "build_robot_scene": "scene",
    "inline_page": "notebook",
    "show_inline": "notebook",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(f"{__name__}.{_LAZY[name]}")
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
