"""Check the built website in headless Chromium (``make docs-check``).

    python docs/check.py [--site build/site] [--chromium /usr/bin/chromium]

Serves the site on loopback and opens every page in Debian's Chromium through
Playwright: each page must load (HTTP 200) with a title and no JavaScript error,
every image on it must have loaded (a decoded width above 0), and every link to
another file of the site must answer 200. Prints one line per failure and a
summary; exits 1 when anything failed.
"""
from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import sys
import threading
from pathlib import Path
from urllib.parse import urldefrag, urljoin, urlparse

ROOT = Path(__file__).resolve().parents[1]


def serve(site: Path) -> tuple[http.server.ThreadingHTTPServer, str]:
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    class Server(http.server.ThreadingHTTPServer):
        def handle_error(self, request, client_address):
            if not isinstance(sys.exc_info()[1], (BrokenPipeError, ConnectionResetError)):
                super().handle_error(request, client_address)  # the browser dropping a transfer is no error

    server = Server(("127.0.0.1", 0), functools.partial(Quiet, directory=str(site)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/"


def check(site: Path, chromium: str) -> list[str]:
    from playwright.sync_api import sync_playwright

    # the theme's own template fragments under _static are assets, not pages
    pages = sorted(p.relative_to(site).as_posix() for p in site.rglob("*.html")
                   if "_sources" not in p.parts and "_static" not in p.parts)
    server, base = serve(site)
    failures, links, images = [], set(), 0
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            for name in pages:
                errors.clear()
                response = page.goto(base + name, wait_until="load")
                if response is None or response.status != 200:
                    failures.append(f"{name}: HTTP {response.status if response else 'no response'}")
                    continue
                if not page.title():
                    failures.append(f"{name}: no title")
                failures += [f"{name}: JavaScript error: {e}" for e in errors]
                for src, width in page.eval_on_selector_all(
                        "img", "els => els.map(e => [e.getAttribute('src'), e.naturalWidth])"):
                    images += 1
                    if not width:
                        failures.append(f"{name}: image {src} did not load")
                for href in page.eval_on_selector_all("a[href]", "els => els.map(e => e.getAttribute('href'))"):
                    url = urldefrag(urljoin(base + name, href))[0]
                    if url.startswith(base):
                        links.add((name, url))
            browser.close()
        import urllib.error
        import urllib.request

        for name, url in sorted(links):
            path = urlparse(url).path
            try:
                with urllib.request.urlopen(url) as r:
                    ok = r.status == 200
            except urllib.error.HTTPError:
                ok = False
            if not ok:
                failures.append(f"{name}: broken link {path}")
    finally:
        server.shutdown()
    print(f"{len(pages)} pages, {images} images, {len({u for _, u in links})} links within the site checked; "
          f"{len(failures)} failures")
    return failures


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", default=str(ROOT / "build" / "site"))
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = ap.parse_args(argv)
    site = Path(args.site)
    if not (site / "index.html").exists():
        print(f"error: {site / 'index.html'} is missing: build the site first (make docs)", file=sys.stderr)
        return 2
    if not Path(args.chromium).exists():
        print(f"error: no Chromium at {args.chromium}: apt-get install chromium", file=sys.stderr)
        return 2
    failures = check(site, args.chromium)
    for line in failures:
        print(line)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
