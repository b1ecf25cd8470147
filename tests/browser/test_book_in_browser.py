"""The built course book in headless Chromium, served over HTTP from 127.0.0.1 as a reader's browser sees it.

Per page: every equation is typeset by the book's own MathJax (no element left as TeX source, no
MathJax error), every image has loaded (chapter pages: at least one figure each), and every internal
link leads to a page that exists and, for ``#fragment`` links, to an element with that id.  The site
is the one tests/test_book.py builds (once per session).
"""

from __future__ import annotations

import functools
import http.server
import threading
from pathlib import Path
from urllib.parse import urldefrag, urljoin

import pytest
from test_book import CHAPTERS, built_book

# the first browser test to need the book builds it (executing the chapters): a longer hang guard
pytestmark = [pytest.mark.browser, pytest.mark.timeout(900, method="signal")]

MATHJAX_TIMEOUT_MS = 60_000   # a limit against hanging only

JS_MATH_DONE = """() => new Promise((resolve) => {
  if (!window.MathJax || !MathJax.Hub) { resolve(false); return; }
  MathJax.Hub.Queue(() => resolve(true));
})"""

JS_PAGE = """() => {
  const maths = Array.from(document.querySelectorAll('.math.notranslate'));  // Sphinx's; MathJax's own output has .math too
  const unrendered = maths.filter(m => !m.querySelector('.MathJax, .MathJax_Display, .MathJax_CHTML, .MathJax_SVG'))
                          .map(m => m.textContent.trim().slice(0, 80));
  const imgs = Array.from(document.querySelectorAll('article img, .bd-article img'));
  return {
    maths: maths.length, unrendered,
    errors: Array.from(document.querySelectorAll('.MathJax_Error, merror')).map(e => e.textContent.slice(0, 80)),
    images: imgs.length,
    brokenImages: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src')),
    links: Array.from(document.querySelectorAll('a[href]')).map(a => a.href),
  };
}"""


@pytest.fixture(scope="module")
def served_book(tmp_path_factory, chromium):
    site = built_book(tmp_path_factory)
    handler = functools.partial(_QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield site, f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def _page_urls(site: Path, base: str):
    return [base + p.relative_to(site).as_posix() for p in sorted(site.rglob("*.html"))
            if not {"_static", "_sources"} & set(p.parts) and p.name not in ("genindex.html", "search.html")]


def test_book_in_chromium_math_renders_figures_load_links_resolve(served_book, browser):
    site, base = served_book
    context = browser.new_context(viewport={"width": 1300, "height": 1000})
    # a reader's browser offline: any request that is not to the book's own server fails the test
    outside = []
    context.route("**/*", lambda route: (route.continue_() if route.request.url.startswith(base)
                                         else (outside.append(route.request.url), route.abort())))
    page = context.new_page()
    problems, targets, ids = [], set(), {}
    try:
        for url in _page_urls(site, base):
            page.goto(url)
            if page.evaluate("() => document.querySelector('.math.notranslate') !== null"):
                # MathJax loads asynchronously; then wait until its queue has typeset the page
                page.wait_for_function("() => window.MathJax && MathJax.Hub && MathJax.isReady",
                                       timeout=MATHJAX_TIMEOUT_MS)
                assert page.evaluate(JS_MATH_DONE), f"{url}: MathJax did not start"
            info = page.evaluate(JS_PAGE)
            ids[url] = set(page.evaluate("() => Array.from(document.querySelectorAll('[id]')).map(e => e.id)"))
            name = url[len(base):]
            if info["unrendered"]:
                problems.append(f"{name}: {len(info['unrendered'])} of {info['maths']} equations not typeset, "
                                f"e.g. {info['unrendered'][:2]}")
            if info["errors"]:
                problems.append(f"{name}: MathJax errors {info['errors'][:3]}")
            if info["brokenImages"]:
                problems.append(f"{name}: images that did not load: {info['brokenImages'][:3]}")
            if name.startswith("notebooks/") and info["images"] == 0:
                problems.append(f"{name}: a chapter page without a figure")
            if name.startswith("notebooks/") and info["maths"] == 0:
                problems.append(f"{name}: a chapter page without an equation")
            targets.update((url, link) for link in info["links"] if link.startswith(base))
        chapters = [u for u in ids if u[len(base):].startswith("notebooks/")]
        assert len(chapters) == len(CHAPTERS), f"chapter pages: {chapters}"

        # every internal link: the page answers 200 and the fragment names an element of it
        for src, link in sorted(targets):
            target, fragment = urldefrag(link)
            target = urljoin(target, "index.html") if target.endswith("/") else target
            if target not in ids:
                resp = page.request.get(target)
                if resp.status != 200:
                    problems.append(f"{src[len(base):]}: link {link[len(base):]} -> HTTP {resp.status}")
                    continue
                if not target.endswith(".html"):
                    continue
                page.goto(target)
                ids[target] = set(page.evaluate("() => Array.from(document.querySelectorAll('[id]')).map(e => e.id)"))
            if fragment and fragment not in ids[target]:
                problems.append(f"{src[len(base):]}: link {link[len(base):]} -> no element #{fragment}")
    finally:
        context.close()
    assert not outside, f"the book tried to load from outside the site: {sorted(set(outside))[:5]}"
    assert not problems, "\n".join(problems[:40])
