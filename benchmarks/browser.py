"""How fast the dashboard answers in a real browser: a server on loopback, Debian's chromium.

    python benchmarks/browser.py [--repeat N] [--chromium PATH]

Measures, with Playwright driving chromium against ``autobalancer serve`` on 127.0.0.1:

* the first page load (navigation to the equilibrium-set map drawn), for a cold server
  (empty caches) and a warm one (a second session);
* a released speed slider of the dry-friction section (a typed value and Enter, which is
  what a release sends: ``value_throttled``) to the redrawn equilibrium-set map
  (target < 150 ms);
* the same for the shaft speed ω to the redrawn stability diagram (the current speed
  marked; target < 300 ms), for the ball drag D (a new curve; same target), and for the
  position of balancer 1 (a new branch: the quick diagram, whose title names the new
  first natural frequency; same target).

Each update uses a speed no earlier update used, so no result comes from a cache. Times
run from the key press in the page (the time stamp of the Enter ``keydown`` event) to the
new plot title in the page's Bokeh document, one animation frame later (the browser has
drawn it); the median of ``--repeat`` updates is compared with the target.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import time
import urllib.request

from playwright.sync_api import sync_playwright

from autobalancer.app.cache import first_natural_frequency
from autobalancer.presets import load

TARGETS = {"map": 0.150, "stability": 0.300}

#: Resolves with the time (performance.now(), ms) at which a plot title containing the
#: fragment is in the Bokeh document and one more frame has been drawn. The document's
#: titles are collected once (then every 30th frame, for new plots) and their texts checked
#: every frame: walking all models every frame would itself load the page being measured.
WAIT_FOR_TITLE = """
(fragment) => new Promise((resolve, reject) => {
  const given_up = performance.now() + 60000;
  let titles = [], frame = 0;
  const check = () => {
    const doc = Bokeh.documents[0];
    if (doc && frame++ % 30 == 0) {
      titles = Array.from(doc.all_models).filter((m) => m.constructor.__name__ == 'Title');
    }
    if (titles.some((m) => m.text.includes(fragment))) {
      requestAnimationFrame(() => resolve(performance.now()));
    } else if (performance.now() > given_up) {
      reject(new Error('no plot title with ' + fragment + ' within 60 s'));
    } else {
      requestAnimationFrame(check);
    }
  };
  check();
})
"""


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def start_server(
    port: int, num_procs: int = 1, env: dict[str, str] | None = None
) -> subprocess.Popen:
    """``autobalancer serve`` on 127.0.0.1:``port`` with ``num_procs`` processes (and the
    environment variables ``env`` added), once it answers on its liveness endpoint (within
    two minutes)."""
    command = [sys.executable, "-m", "autobalancer.cli", "serve", "--port", str(port)]
    proc = subprocess.Popen(
        [*command, "--num-procs", str(num_procs)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, **(env or {})},
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/liveness", timeout=2):
                return proc
        except OSError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("the dashboard server did not start")


def load_page(browser, url: str) -> tuple[object, float]:
    """A new page and the seconds from navigation to the drawn equilibrium-set map."""
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    start = time.perf_counter()
    page.goto(url)
    page.wait_for_function("() => window.Bokeh && Bokeh.documents.length > 0", timeout=120000)
    page.evaluate(WAIT_FOR_TITLE, "Equilibrium set at Ω")
    return page, time.perf_counter() - start


#: Records in the page when Enter goes down (the time stamp of the key event itself, so that
#: Playwright's own delay in delivering the key press is not counted).
RECORD_ENTER = """
() => {
  window.__pressed = null;
  if (!window.__enter_listener) {
    window.__enter_listener = true;
    document.addEventListener('keydown', (e) => {
      if (e.key == 'Enter') { window.__pressed = e.timeStamp; }
    }, true);
  }
}
"""


def timed_entry(page, field, value: str, fragment: str) -> float:
    """Seconds from Enter in ``field`` (with ``value`` typed) to a title with ``fragment``."""
    field.fill(value)
    page.evaluate(RECORD_ENTER)
    field.press("Enter")
    drawn = page.evaluate(WAIT_FOR_TITLE, fragment)
    return (drawn - page.evaluate("() => window.__pressed")) / 1000.0


def report(name: str, times: list[float], target: float | None) -> None:
    median = statistics.median(times)
    spread = f"min {min(times) * 1e3:.0f} ms, max {max(times) * 1e3:.0f} ms"
    verdict = ""
    if target is not None:
        verdict = f"; target < {target * 1e3:.0f} ms: " + ("met" if median < target else "NOT met")
    print(f"{name}: median {median * 1e3:.0f} ms ({spread}, n = {len(times)}){verdict}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="updates per measurement (15)")
    parser.add_argument(
        "--chromium",
        default=shutil.which("chromium") or "/usr/bin/chromium",
        help="chromium executable (Debian's by default)",
    )
    args = parser.parse_args()
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    server = start_server(port)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(
                executable_path=args.chromium, args=["--no-sandbox", "--disable-gpu"]
            )
            cold_page, cold = load_page(browser, url)
            cold_page.close()
            page, warm = load_page(browser, url)
            report("first page load, cold server", [cold], None)
            report("first page load, warm server", [warm], None)

            speed = page.locator("input").first  # the drive speed Ω of the friction section
            speeds = [f"{230 + 3.1 * k + 0.05:.4g}" for k in range(args.repeat)]  # e.g. 233.2
            map_times = [timed_entry(page, speed, w, f"Ω = {w} rad/s") for w in speeds]
            report("released speed -> equilibrium-set map", map_times, TARGETS["map"])

            page.get_by_text("Flexible shaft (paper 000)").first.click()
            page.evaluate(WAIT_FOR_TITLE, "Stability of the balanced state:")
            page.evaluate(WAIT_FOR_TITLE, "Stability of the balanced state over speed")
            shaft = page.locator(".shaft-speed input").first
            stability_times = [
                timed_entry(page, shaft, f"{200 + 7 * k}", f"ω = {200 + 7 * k} rad/s (dashed)")
                for k in range(args.repeat)
            ]
            report("released ω -> stability diagram", stability_times, TARGETS["stability"])
            drag = page.locator(".shaft-drag input").first
            drags = [f"{1.05 + 0.5 * k:.3g}" for k in range(args.repeat)]  # 1.05, 1.55, ...
            # the (ω, D) map's title names D; it arrives in the message with the new curve
            drag_times = [timed_entry(page, drag, d, f"D = {d} N m s)") for d in drags]
            report("released D -> stability diagram (new curve)", drag_times, TARGETS["stability"])
            # A new balancer position needs a new branch (on a worker); the diagram's title
            # names the new first natural frequency, which the position changes.
            shaft_params = load("flexible-shaft").params
            position = page.locator(".shaft-z1 input").first
            position_times = []
            for k in range(args.repeat):
                z1 = round(0.25 + 0.02 * k + (0.02 if k >= 12 else 0.0), 2)  # never 0.5
                z = (z1, shaft_params.balancer_z[1])
                w1 = first_natural_frequency(shaft_params.replace(balancer_z=z))
                fragment = f"ω₁ = {w1:.4g} rad/s"
                position_times.append(timed_entry(page, position, f"{z1:g}", fragment))
            report(
                "released z_b1 -> stability diagram (new branch)",
                position_times,
                TARGETS["stability"],
            )
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    main()
