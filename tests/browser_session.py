"""What the tests in a real browser share: Debian's chromium driven by Playwright, a
dashboard server on loopback (module-scoped fixtures ``server`` and ``browser``; a test
module takes them by ``from browser_session import browser, server``), and the scripts
that read the page.

.ci/run installs chromium (Debian package); elsewhere the tests that use ``browser`` skip
when no chromium is on the PATH (``pytestmark = browser_only``) or Playwright is missing.
"""

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
browser_only = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")

TITLES = (
    "() => Array.from(Bokeh.documents[0].all_models)"
    ".filter(m => m.constructor.__name__ == 'Title').map(m => m.text)"
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: The server's log (its stderr), quoted by a failing wait: an exception in a callback
#: shows there, not in the browser.
SERVER_LOG: list[Path] = []


def server_log_tail(lines: int = 15) -> str:
    if not SERVER_LOG or not SERVER_LOG[0].exists():
        return ""
    tail = SERVER_LOG[0].read_text(errors="replace").splitlines()[-lines:]
    return "\nserver log:\n" + "\n".join(tail)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    port = free_port()
    env = dict(os.environ, AUTOBALANCER_NUM_THREADS="2")
    log = tmp_path_factory.mktemp("server") / "stderr.txt"
    SERVER_LOG[:] = [log]
    err = log.open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "autobalancer.cli", "serve", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=err,
        env=env,
    )
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url + "liveness", timeout=2):
                break
        except OSError:
            time.sleep(0.3)
    else:
        proc.kill()
        pytest.fail("the dashboard server did not start")
    yield url
    proc.terminate()
    proc.wait(timeout=20)
    err.close()


@pytest.fixture(scope="module")
def browser():
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=CHROMIUM,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
            ],
        )
        yield b
        b.close()


def wait_for_title(page, fragment: str, timeout: float = 60.0) -> list[str]:
    deadline = time.monotonic() + timeout
    titles: list[str] = []
    while time.monotonic() < deadline:
        titles = page.evaluate(TITLES)
        if any(fragment in t for t in titles):
            return titles
        time.sleep(0.1)
    pytest.fail(f"no plot title with {fragment!r}; titles: {titles}{server_log_tail()}")


#: The page's and its main area's scroll widths, the window's width, and every plot,
#: canvas, text, input, button and link (shadow roots included) not inside [0, innerWidth].
OUTSIDE = """
() => {
  const vw = window.innerWidth, out = [];
  const main = document.getElementById('main');
  const walk = (root) => {
    for (const el of root.querySelectorAll(
        'canvas, .bk-Figure, .markdown, p, h2, h3, h4, table, input, select, button, a')) {
      const r = el.getBoundingClientRect();
      if (r.width > 0 && (r.right > vw + 0.5 || r.left < -0.5)) {
        out.push(`${el.tagName}.${String(el.className).slice(0, 40)} [${r.left}, ${r.right}]`);
      }
    }
    for (const el of root.querySelectorAll('*')) { if (el.shadowRoot) { walk(el.shadowRoot); } }
  };
  walk(document);
  return {
    page: document.documentElement.scrollWidth, main: main.scrollWidth,
    main_width: main.clientWidth, width: vw, outside: out,
  };
}
"""


def open_page(browser, url: str, width: int = 1400):
    """A new page at ``url``, ``width`` px wide, once its friction map is drawn; and the
    list its console and page errors go to."""
    page = browser.new_page(viewport={"width": width, "height": 1000})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url, timeout=120000)
    page.wait_for_selector("canvas", timeout=120000)
    wait_for_title(page, "Equilibrium set at Ω", timeout=120)
    return page, errors
