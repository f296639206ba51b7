"""docs/browser_check.py, the headless-Chromium check of the built site, passes a site whose pages
render and names every fault of one whose pages do not (broken image, console error, an
off-machine request, a wrong title, missing thumbnails, an example page without its figure, a
page or stylesheet of the site that loads from off the machine)."""

import importlib.util
import shutil
import struct
import zlib

import pytest

from conftest import REPO

if shutil.which("chromium") is None:
    pytest.skip("no chromium on PATH (.ci/run installs Debian's)", allow_module_level=True)

spec = importlib.util.spec_from_file_location("browser_check", REPO / "docs" / "browser_check.py")
browser_check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(browser_check)


def png(path):
    """A 2×2 PNG."""
    def chunk(kind, data):
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc
    raw = b"".join(b"\0" + b"\xff\x00\x00" * 2 for _ in range(2))
    header = struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


GALLERY = browser_check.PAGES["auto_examples/index.html"][1]


def site(root, *, index_body="", gallery_images=GALLERY, example_title=None, figureless=None):
    """A folder with the three pages the check opens and a page per example with its figure
    (but for the example ``figureless``)."""
    html = root / "_build" / "html"
    (html / "_images").mkdir(parents=True)
    pages = {}
    for page, (title, images) in browser_check.PAGES.items():
        count = gallery_images if page == "auto_examples/index.html" else images
        for k in range(count):
            png(html / "_images" / f"figure{k}.png")
        if page.endswith("01_lq_game_feedback_nash.html") and example_title:
            title = example_title
        pages[page] = [title, "".join(f'<img src="{{up}}_images/figure{k}.png" alt="">'
                                      for k in range(count))]
        pages[page][1] += index_body if page == "index.html" else \
            '<a href="https://example.org/">a link</a>'
    for example in browser_check.EXAMPLES:
        page = f"auto_examples/{example.parent.name}/{example.stem}.html"
        figure = f"sphx_glr_{example.stem}_001.png"
        png(html / "_images" / figure)
        pages.setdefault(page, [example.stem, ""])
        if example.stem != figureless:
            pages[page][1] += f'<img src="{{up}}_images/{figure}" alt="">'
    for page, (title, body) in pages.items():
        path = html / page
        path.parent.mkdir(parents=True, exist_ok=True)
        body = body.replace("{up}", "../" * page.count("/"))
        path.write_text(f"<!doctype html><html><head><title>{title}</title></head>"
                        f"<body>{body}</body></html>")
    return html


def test_a_site_that_renders_passes(tmp_path, capsys):
    html = site(tmp_path)
    assert browser_check.main([str(html)]) == 0
    assert len(list((html.parent / "screenshots").glob("*.png"))) == 3
    assert f"{GALLERY} of {GALLERY} images loaded" in capsys.readouterr().out


def test_every_fault_is_named(tmp_path, capsys):
    bad = ('<img src="missing.png" alt=""><script>console.error("boom")</script>'
           '<img src="http://127.0.0.1:9/far.png" alt="">')
    html = site(tmp_path, index_body=bad, gallery_images=3, example_title="something else",
                figureless="02_passive_learning")
    (html / "other.html").write_text('<link href="https://cdn.example.org/x.css" rel="stylesheet">')
    (html / "_static").mkdir()
    (html / "_static" / "font.css").write_text("@font-face {src: url(https://fonts.example.org/x)}")
    assert browser_check.main([str(html)]) == 1
    out = capsys.readouterr().out
    assert "index.html: broken image: " in out and "missing.png" in out
    assert "index.html: console error: boom" in out
    assert "index.html: off-machine request: http://127.0.0.1:9/far.png" in out
    assert f"auto_examples/index.html: 3 images loaded, expected at least {GALLERY}" in out
    assert "other.html: loads <link href=\"https://" in out
    assert "_static/font.css: loads url(https://" in out
    assert "auto_examples/hypotheses/02_passive_learning.html shows no figure of its own" in out
    assert "does not contain 'feedback Nash equilibrium'" in out
