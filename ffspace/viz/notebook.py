"""The offline playback page shown inline in a Jupyter notebook.

A page that :func:`ffspace.viz.export_html` writes is a whole HTML document
with meshcat's viewer inside.  Put into a notebook's output as it is, its
script and style would run in the notebook's own page; here it goes into an
``<iframe srcdoc=...>`` instead, as meshcat's own ``render_static`` does, so
the scene plays in its own document, with no server (nothing outlives the
kernel) and no network.  The iframe is not sandboxed: in a sandboxed
``srcdoc`` frame (an opaque origin, where ``localStorage``, which the viewer
uses, is refused) Chromium drew an empty scene; the page is ffspace's own.

:class:`InlinePage` has the ``_repr_html_`` that Jupyter calls, so this
module needs no IPython.
"""

from __future__ import annotations

import html
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import FFSpaceError
from ..trajectory import Trajectory

__all__ = ["DEFAULT_HEIGHT_PX", "InlinePage", "inline_page", "show_inline"]

#: Height of the inline viewer (CSS pixels); its width is the notebook's.
DEFAULT_HEIGHT_PX = 480


class InlinePage:
    """A playback page that a notebook shows inline, in an iframe.

    Parameters
    ----------
    page
        The page's HTML (a whole document, as :func:`ffspace.viz.export_html` writes).
    height_px
        Height of the viewer in the notebook.

    Raises
    ------
    ValueError
        If ``height_px`` is not a positive integer.
    """

    def __init__(self, page: str, height_px: int = DEFAULT_HEIGHT_PX) -> None:
        if isinstance(height_px, bool) or not isinstance(height_px, int) or height_px <= 0:
            raise ValueError(f"height_px must be a positive integer, not {height_px!r}")
        self.page = page
        self.height_px = height_px

    def _repr_html_(self) -> str:
        # quote=True: the page's own quotes cannot end the attribute; the browser unescapes srcdoc
        return (f'<iframe srcdoc="{html.escape(self.page, quote=True)}" '
                f'style="width: 100%; height: {self.height_px}px; border: 1px solid #ddd;" '
                f'title="ffspace playback"></iframe>')

    def __repr__(self) -> str:
        return f"InlinePage({len(self.page)} characters, height_px={self.height_px})"


def inline_page(path: str | os.PathLike[str], height_px: int = DEFAULT_HEIGHT_PX) -> InlinePage:
    """A written playback page (``ffspace play DIR --html FILE``, ``playback.html``), for inline display.

    Parameters
    ----------
    path
        The HTML file.
    height_px
        Height of the viewer in the notebook.

    Returns
    -------
    InlinePage
        Shown by Jupyter when it is a cell's value (or passed to ``IPython.display.display``).

    Raises
    ------
    FFSpaceError
        If the file cannot be read as text.
    """
    path = Path(path)
    try:
        page = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise FFSpaceError(f"{path}: cannot read the playback page: {reason}") from None
    return InlinePage(page, height_px)


def show_inline(servicer: Any, trajectory: Trajectory, height_px: int = DEFAULT_HEIGHT_PX,
         mesh_dirs: Sequence[str | os.PathLike[str]] = (),
         package_dirs: Sequence[str | os.PathLike[str]] = (), **export_options: Any) -> InlinePage:
    """The playback of a motion, for inline display: :func:`ffspace.viz.export_html` without a file left behind.

    Parameters
    ----------
    servicer
        The :class:`ffspace.model.ServicerModel`.
    trajectory
        The motion.
    height_px
        Height of the viewer in the notebook.
    mesh_dirs, package_dirs
        Where meshes may come from, as for :func:`ffspace.viz.export_html`.
    **export_options
        Further options of :func:`ffspace.viz.export_html` (``fps``, ``play``, ``mesh_budget``).

    Returns
    -------
    InlinePage

    Raises
    ------
    TrajectoryError
        If the trajectory does not match the servicer.
    """
    from .playback import export_html

    # the page is written to a private folder and read back: one code path with the shared file
    with tempfile.TemporaryDirectory(prefix="ffspace-inline-") as tmp:
        path = export_html(servicer, trajectory, Path(tmp) / "playback.html", mesh_dirs=mesh_dirs,
                           package_dirs=package_dirs, **export_options)
        return inline_page(path, height_px)
