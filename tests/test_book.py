"""The course book (docs/build.py): built once per test session into a temporary directory, then checked
as files: every chapter page, its figures, the live-explorer notes, offline math, no broken internal link.

tests/browser/test_book_in_browser.py opens the same build in Chromium.
"""

from __future__ import annotations

import html.parser
import importlib.util
import json
import re
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHAPTERS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _load_builder():
    spec = importlib.util.spec_from_file_location("uuvlib_book_build", ROOT / "docs" / "build.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def built_book(tmp_path_factory) -> Path:
    """The site's directory, built at most once per session (shared with the browser test)."""
    out = tmp_path_factory.getbasetemp() / "book" / "html"
    done, failed = out.parent / "BUILT", out.parent / "FAILED"
    if failed.exists():       # built once per session: a failed build is not retried by the next test
        pytest.fail(f"the book did not build (see the first test that tried):\n{failed.read_text()[-3000:]}",
                    pytrace=False)
    if not done.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            _load_builder().build(out, cache_dir=None)
        except Exception as exc:
            failed.write_text(str(exc))
            raise
        done.write_text("ok")
    return out


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    return built_book(tmp_path_factory)


class _Page(html.parser.HTMLParser):
    """ids, links, images and scripts of one HTML page."""

    def __init__(self):
        super().__init__()
        self.ids, self.links, self.imgs, self.scripts, self.css = set(), [], [], [], []
        self.classes = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if a.get("class"):
            self.classes.extend(a["class"].split())
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        if tag == "img" and a.get("src"):
            self.imgs.append(a["src"])
        if tag == "script" and a.get("src"):
            self.scripts.append(a["src"])
        if tag == "link" and a.get("href"):
            self.css.append(a["href"])


def _parse(path: Path) -> _Page:
    p = _Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def _pages(site: Path):
    return sorted(p for p in site.rglob("*.html") if "_static" not in p.parts and "_sources" not in p.parts)


def _is_external(url: str) -> bool:
    return bool(urlsplit(url).scheme) or url.startswith("//")


def test_book_has_every_chapter_errata_homework_and_api_pages(site):
    for nb in CHAPTERS:
        page = site / "notebooks" / f"{nb.stem}.html"
        assert page.exists(), f"no page for {nb.name}"
        title = json.loads(nb.read_text())["cells"][0]["source"][0].lstrip("# ").strip()
        assert title.split("—")[0].strip() in page.read_text(encoding="utf-8"), nb.name
    for name in ("index.html", "ERRATA.html", "homework/README.html", "api.html"):
        assert (site / name).exists(), name
    api = (site / "api.html").read_text(encoding="utf-8")
    for obj in ("uuvlib.simulate", "uuvlib.VehicleParams", "uuvlib.PID", "uuvlib.MRAC", "uuvlib.widgets.StepExplorer"):
        assert f'id="{obj}"' in api, f"API reference lacks {obj}"


def test_every_chapter_page_shows_its_figures_as_images_in_the_site(site):
    for nb in CHAPTERS:
        source = "\n".join("".join(c["source"]) for c in json.loads(nb.read_text())["cells"] if c["cell_type"] == "code")
        page_path = site / "notebooks" / f"{nb.stem}.html"
        page = _parse(page_path)
        draws = len(re.findall(r"plt\.subplots|plt\.figure|StepExplorer\(|compare_figure|step_figure", source))
        pngs = [s for s in page.imgs if s.endswith(".png")]
        assert len(pngs) >= min(draws, 1), f"{nb.name}: draws figures but its page has no image"
        for src in page.imgs:
            f = (page_path.parent / unquote(src)).resolve()
            assert f.is_file() and f.stat().st_size > 1000, f"{nb.name}: image {src} missing or empty"


def test_live_explorers_are_a_picture_and_a_note_not_a_dead_widget(site):
    for nb in CHAPTERS:
        text = (site / "notebooks" / f"{nb.stem}.html").read_text(encoding="utf-8")
        n_explorers = len(re.findall(r"^\s*\w+\s*=\s*uv\.widgets\.StepExplorer\(", nb.read_text(), re.M))
        assert "application/vnd.jupyter.widget-view+json" not in text, nb.name
        assert text.count("uuv-live-note") >= n_explorers, f"{nb.name}: {n_explorers} explorers, fewer notes"
        if n_explorers:
            # the note sits right under the explorer's picture
            note = text.index("uuv-live-note")
            assert "<img" in text[max(0, note - 3000):note], f"{nb.name}: no picture above the live-explorer note"


def test_book_loads_nothing_from_the_network_and_ships_its_mathjax(site):
    for page_path in _pages(site):
        page = _parse(page_path)
        remote = [u for u in page.scripts + page.css + page.imgs if _is_external(u)]
        assert not remote, f"{page_path.relative_to(site)} loads {remote}"
    chapter = _parse(site / "notebooks" / "01-pid.html")
    mj = [s for s in chapter.scripts if "MathJax.js" in s]
    assert mj, "no MathJax script on the chapter page"
    assert (site / "notebooks" / urlsplit(mj[0]).path).resolve().is_file()
    assert "math" in chapter.classes


def test_no_internal_link_of_the_book_is_broken(site):
    ids = {p.resolve(): _parse(p).ids for p in _pages(site)}
    broken, errata_links = [], 0
    for page_path in _pages(site):
        for href in _parse(page_path).links:
            if _is_external(href) or href.startswith("mailto:"):
                continue
            parts = urlsplit(href)
            target = (page_path.parent / unquote(parts.path)).resolve() if parts.path else page_path.resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{page_path.relative_to(site)}: {href} (no file)")
            elif parts.fragment and target.suffix == ".html" and parts.fragment not in ids.get(target, set()):
                broken.append(f"{page_path.relative_to(site)}: {href} (no #{parts.fragment})")
            if "notebooks" in page_path.parts and target.name == "ERRATA.html":
                errata_links += 1
    assert not broken, "broken links:\n" + "\n".join(broken[:40])
    assert errata_links >= len(CHAPTERS), "the chapters' links to ERRATA.md did not become links into the book"
