"""Tests of ffspace.viz.notebook: the playback page inline (the notebooks: tests/test_examples_notebooks.py)."""

from __future__ import annotations

import html
import re

import pytest

from ffspace.errors import FFSpaceError
from ffspace.model import load_servicer
from ffspace.viz import inline_page, show_inline
from ffspace.viz.notebook import InlinePage
from ffspace.viz.playback import HTML_MARK, export_html
from conftest import html_commands, paper_motion


@pytest.fixture(scope="module")
def paper(paper_urdf):
    return load_servicer(paper_urdf)


def _srcdoc(markup: str) -> str:
    match = re.fullmatch(r'<iframe srcdoc="([^"]*)" style="[^"]*height: (\d+)px;[^"]*" title="[^"]*"></iframe>', markup)
    assert match, markup[:200]
    return html.unescape(match.group(1))


def test_inline_page_embeds_the_written_page_exactly(paper, tmp_path):
    path = export_html(paper, paper_motion(paper), tmp_path / "play.html", fps=10.0)
    shown = inline_page(path, height_px=300)
    markup = shown._repr_html_()
    # the whole page sits in one attribute: no quote of the page ends it, and it unescapes to the file
    assert _srcdoc(markup) == path.read_text(encoding="utf-8")
    assert 'height: 300px' in markup
    assert "<script" not in markup.split('srcdoc="', 1)[0]


def test_show_inline_leaves_no_file_behind(paper, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shown = show_inline(paper, paper_motion(paper), fps=10.0)
    assert list(tmp_path.iterdir()) == []
    page = _srcdoc(shown._repr_html_())
    assert HTML_MARK in page and "MeshCat.Viewer" in page
    objects = {c["path"] for c in html_commands(page) if c["type"] == "set_object"}
    assert {f"/meshcat/ffspace/robot/{link}/visual_0" for link in ("base", "link1", "link2")} <= objects


def test_a_page_with_quotes_and_ampersands_survives_the_attribute():
    page = '<!DOCTYPE html><p title="a &amp; b">x</p><script>var s = "\'</iframe>";</script>'
    assert _srcdoc(InlinePage(page)._repr_html_()) == page


@pytest.mark.parametrize("height", [0, -5, 2.5, True, "480"])
def test_a_bad_height_is_refused(height):
    with pytest.raises(ValueError, match="height_px must be a positive integer"):
        InlinePage("<p>", height)


def test_a_missing_page_is_one_line_naming_the_file(tmp_path):
    with pytest.raises(FFSpaceError) as info:
        inline_page(tmp_path / "none.html")
    message = str(info.value)
    assert "\n" not in message and "none.html" in message and "cannot read the playback page" in message


def test_a_binary_file_is_refused_cleanly(tmp_path):
    path = tmp_path / "page.html"
    path.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(FFSpaceError, match="page.html: cannot read the playback page"):
        inline_page(path)
