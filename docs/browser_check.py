"""Open the built site in headless Chromium and check that its pages render.

    python docs/browser_check.py [docs/_build/html]

For the front page, the gallery's index and one example's page: the page loads with its title,
every image on it loads (complete, with a nonzero natural size: no broken image, the gallery's
thumbnails and the example's figures included), the browser logs no console error, no uncaught
exception and no failed load, and nothing is requested off this machine (only file: and data:
URLs); every example has its page with its figures; and no page or stylesheet of the whole
site loads anything from off this machine
(a script, stylesheet, font, image or frame with an http(s) address). Screenshots (each page
from its top) land in docs/_build/screenshots/. Exits 1 naming every failure.

Chromium (Debian's ``chromium``) is driven through the DevTools protocol over a pipe
(``--remote-debugging-pipe``: JSON messages on file descriptors 3 and 4), so no package beyond
the standard library is needed; it runs with a new, empty profile and its background networking
off.
"""

from __future__ import annotations

import base64
import json
import os
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parent

EXAMPLES = sorted((DOCS.parent / "examples").rglob("[0-9][0-9]_*.py"))
#: page -> (what its title contains, the least number of images it must show: the gallery's
#: index one thumbnail per example)
PAGES = {
    "index.html": ("intentdemo", 0),
    "auto_examples/index.html": ("Examples", len(EXAMPLES)),
    "auto_examples/getting_started/01_lq_game_feedback_nash.html": ("feedback Nash equilibrium", 1),
}
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--no-first-run", "--disable-sync", "--disable-quic",
         "--window-size=1280,1600", "--remote-debugging-pipe"]
TIMEOUT_S = 60.0
SHOT_HEIGHT = 4000          #: screenshots show the page from its top, down to this many pixels

#: Every image decoded (lazy ones made eager), then each one's source and whether it loaded.
IMAGES_JS = """
(async () => {
  const images = [...document.images];
  images.forEach(i => { i.loading = "eager"; });
  await Promise.all(images.map(i => i.decode().catch(() => null)));
  return JSON.stringify(images.map(i => ({src: i.currentSrc || i.src,
                                          ok: i.complete && i.naturalWidth > 0})));
})()
"""


class Browser:
    """One headless Chromium, spoken to in DevTools protocol messages over a pipe."""

    def __init__(self, executable: str):
        self.profile = tempfile.mkdtemp(prefix="intentdemo-chromium-")
        to_child, self._write = os.pipe()
        self._read, from_child = os.pipe()
        # the protocol's file descriptors are 3 (commands in) and 4 (replies out)
        command = f'exec 3<&{to_child} 4>&{from_child}; exec "$0" "$@"'
        self.process = subprocess.Popen(
            ["bash", "-c", command, executable, *FLAGS, f"--user-data-dir={self.profile}",
             "about:blank"], pass_fds=(to_child, from_child),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        os.close(to_child)
        os.close(from_child)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict] = []

    def close(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._write)
        os.close(self._read)
        shutil.rmtree(self.profile, ignore_errors=True)

    def _message(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            ready, _, _ = select.select([self._read], [], [], max(0.0, deadline - time.monotonic()))
            chunk = os.read(self._read, 1 << 20) if ready else b""
            if not chunk:
                stderr = self.process.stderr.read1(4000).decode(errors="replace") \
                    if self.process.poll() is not None else ""
                raise RuntimeError("Chromium did not answer in time" if not ready else
                                   f"Chromium exited (code {self.process.poll()}): {stderr}")
            self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        """The result of one command; the events that arrive meanwhile are kept in ``events``."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + TIMEOUT_S
        while True:
            reply = self._message(deadline)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str, session: str) -> None:
        deadline = time.monotonic() + TIMEOUT_S
        while not any(e.get("method") == method and e.get("sessionId") == session
                      for e in self.events):
            self.events.append(self._message(deadline))


def problems_in(events: list[dict], session: str) -> list[str]:
    """Console errors, uncaught exceptions, failed loads and off-machine requests of a page."""
    found = []
    for e in (e for e in events if e.get("sessionId") == session):
        method, p = e.get("method"), e.get("params", {})
        if method == "Runtime.consoleAPICalled" and p["type"] in ("error", "assert"):
            found.append("console error: " + " ".join(str(a.get("value", a.get("description")))
                                                       for a in p.get("args", [])))
        elif method == "Runtime.exceptionThrown":
            found.append("uncaught exception: " + p["exceptionDetails"].get("text", ""))
        elif method == "Log.entryAdded" and p["entry"]["level"] == "error":
            found.append(f"browser error: {p['entry']['text']} {p['entry'].get('url', '')}")
        elif method == "Network.loadingFailed":
            found.append(f"failed load: {p.get('errorText')} (request {p.get('requestId')})")
        elif method == "Network.requestWillBeSent":
            url = p["request"]["url"]
            if not url.startswith(("file:", "data:", "about:")):
                found.append(f"off-machine request: {url}")
    return found


#: a tag that loads its http(s) address, or a stylesheet's url(http…)
REMOTE = re.compile(r"<(?:script|img|iframe|source|audio|video|embed)\b[^>]*\ssrc=[\"']?"
                    r"(?:https?:)?//"
                    r"|<link\b(?=[^>]*\brel=[\"']?(?:stylesheet|preload|icon|modulepreload))"
                    r"[^>]*\bhref=[\"']?(?:https?:)?//|url\([\"']?(?:https?:)?//", re.I)


def remote_resources(html: Path) -> list[str]:
    """Every page and stylesheet of the site that would load something from off this machine."""
    return [f"{path.relative_to(html)}: loads {m.group(0)}…"
            for path in sorted(html.rglob("*")) if path.suffix in (".html", ".css")
            for m in REMOTE.finditer(path.read_text(errors="replace"))]


def gallery_pages(html: Path) -> list[str]:
    """Every example has its gallery page, showing at least one figure of its own that exists."""
    found = []
    for example in EXAMPLES:
        page = html / "auto_examples" / example.parent.name / f"{example.stem}.html"
        if not page.is_file():
            found.append(f"{example.relative_to(DOCS.parent)} has no gallery page {page.name}")
            continue
        figures = re.findall(rf'<img[^>]*src="([^"]*sphx_glr_{example.stem}_\d+\.png)"',
                             page.read_text())
        if not figures or not all((page.parent / f).is_file() for f in figures):
            found.append(f"{page.relative_to(html)} shows no figure of its own")
    return found


def check_page(browser: Browser, html: Path, page: str, title_has: str, min_images: int,
               shots: Path) -> list[str]:
    target = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
    session = browser.send("Target.attachToTarget",
                           {"targetId": target, "flatten": True})["sessionId"]
    for domain in ("Page", "Runtime", "Log", "Network"):
        browser.send(f"{domain}.enable", session=session)
    browser.send("Page.navigate", {"url": (html / page).as_uri()}, session=session)
    browser.wait_for("Page.loadEventFired", session)
    result = browser.send("Runtime.evaluate", {"expression": IMAGES_JS, "awaitPromise": True,
                                               "returnByValue": True}, session=session)
    images = json.loads(result["result"]["value"])
    title = browser.send("Runtime.evaluate", {"expression": "document.title",
                                              "returnByValue": True}, session=session)
    size = browser.send("Page.getLayoutMetrics", session=session)["cssContentSize"]
    clip = {"x": 0, "y": 0, "width": size["width"], "height": min(size["height"], SHOT_HEIGHT),
            "scale": 1}
    shot = browser.send("Page.captureScreenshot", {"format": "png", "clip": clip,
                                                   "captureBeyondViewport": True}, session=session)
    out = shots / (page.replace("/", "_").removesuffix(".html") + ".png")
    out.write_bytes(base64.b64decode(shot["data"]))
    failures = problems_in(browser.events, session)
    failures += [f"broken image: {i['src']}" for i in images if not i["ok"]]
    if title_has not in title["result"]["value"]:
        failures.append(f"title {title['result']['value']!r} does not contain {title_has!r}")
    loaded = sum(i["ok"] for i in images)
    if loaded < min_images:
        failures.append(f"{loaded} images loaded, expected at least {min_images}")
    browser.send("Target.closeTarget", {"targetId": target})
    print(f"{page}: {loaded} of {len(images)} images loaded, "
          f"{'OK' if not failures else f'{len(failures)} problem(s)'}; screenshot {out}")
    return [f"{page}: {f}" for f in failures]


def main(argv: list[str]) -> int:
    html = Path(argv[0] if argv else DOCS / "_build" / "html").resolve()
    executable = shutil.which("chromium") or shutil.which("chromium-browser")
    if executable is None:
        print("browser_check: no chromium on PATH (Debian: apt-get install chromium)")
        return 1
    missing = [p for p in PAGES if not (html / p).is_file()]
    if missing:
        print(f"browser_check: {html} has no {', '.join(missing)}: build the site first")
        return 1
    shots = html.parent / "screenshots"
    shots.mkdir(exist_ok=True)
    browser = Browser(executable)
    try:
        failures = [f for page, (title, images) in PAGES.items()
                    for f in check_page(browser, html, page, title, images, shots)]
    finally:
        browser.close()
    failures += remote_resources(html) + gallery_pages(html)
    for f in failures:
        print("FAIL", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
