"""The dashboard in a real browser: Debian's chromium driven by Playwright.

.ci/run installs chromium (Debian package); elsewhere these tests skip when no chromium
is on the PATH.
"""

import time

import pytest
from browser_session import (
    OUTSIDE,
    TITLES,
    browser_only,
    open_page,
    wait_for_title,
)

pytest.importorskip("playwright.sync_api")

pytestmark = browser_only


def _open(browser, url):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    # The suite's other process may be busy (a wheel built and installed, numba compiling):
    # the page's speed is the benchmarks' business, not this one's.
    page.goto(url, timeout=120000)
    page.wait_for_selector("canvas", timeout=120000)
    return page, errors


def _shaft_tab(page) -> None:
    page.get_by_text("Flexible shaft (paper 000)").first.click()
    wait_for_title(page, "Stability of the balanced state")


#: How many elements of the page (shadow roots included) link the stylesheet named.
LINKS_TO = """
(name) => {
  let count = 0;
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.tagName == 'LINK' && el.href.split('?')[0].endsWith('/' + name)) { count++; }
      if (el.shadowRoot) { walk(el.shadowRoot); }
    }
  };
  walk(document);
  return count;
}
"""


def test_page_loads_without_console_errors(server, browser):
    page, errors = _open(browser, server)
    assert page.title() == "autobalancer"
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s")
    _shaft_tab(page)
    wait_for_title(page, "Stability of the balanced state over speed ω and ball drag D\n(star")
    assert errors == []
    # The shaft's tab, built when opened, shares the page's design: Bootstrap's stylesheet is
    # linked once, not in every component (that made each redraw 0.1 s slower).
    assert page.evaluate(LINKS_TO, "bootstrap.min.css") == 1
    page.close()


def test_typing_a_speed_redraws_the_map(server, browser):
    page, errors = _open(browser, server)
    field = page.locator("input").first
    assert field.input_value() == "216.4"
    field.fill("250")
    field.press("Enter")
    wait_for_title(page, "Equilibrium set at Ω = 250 rad/s")
    assert errors == []
    page.close()


#: Counts, in the page, BokehJS's layout passes from the page root (each measures every
#: component of the page) in ``window.__layouts``.
COUNT_LAYOUTS = """
() => {
  window.__layouts = 0;
  const View = Bokeh.require("models/layouts/layout_dom").LayoutDOMView;
  const compute_layout = View.prototype.compute_layout;
  View.prototype.compute_layout = function(...args) {
    if (this.is_layout_root) { window.__layouts++; }
    return compute_layout.apply(this, args);
  };
}
"""

#: The text of the friction section's summary (in its component's shadow root).
SUMMARY_TEXT = """
() => {
  const texts = [];
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) { walk(el.shadowRoot); }
      else if (el.tagName == 'TABLE') { texts.push(el.textContent); }
    }
  };
  walk(document);
  return texts.join(' ');
}
"""


def test_a_new_map_and_summary_do_not_lay_out_the_page_again(server, browser):
    page, errors = _open(browser, server)
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s")
    # the parts below the map join after the page has loaded (one per tick): their layout
    # passes are the page's build, not the update's
    page.wait_for_selector("text=Start-up: direct or staged", timeout=30000)
    time.sleep(1.0)
    before = page.evaluate(SUMMARY_TEXT)
    page.evaluate(COUNT_LAYOUTS)
    field = page.locator("input").first
    field.fill("260")
    field.press("Enter")
    wait_for_title(page, "Equilibrium set at Ω = 260 rad/s")
    deadline = time.monotonic() + 10
    while page.evaluate(SUMMARY_TEXT) == before and time.monotonic() < deadline:
        time.sleep(0.1)
    assert page.evaluate(SUMMARY_TEXT) != before  # the summary follows the map
    # A Bokeh Div (or Panel's HTML pane) as the summary lays out the whole page again on
    # every new text (20–25 ms of each update, docs/dashboard.md).
    assert page.evaluate("() => window.__layouts") == 0
    assert errors == []
    page.close()


def test_dragging_the_speed_slider_redraws_the_map(server, browser):
    page, errors = _open(browser, server)
    handle = page.locator(".noUi-handle").first
    box = handle.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(box["x"] + 120, box["y"] + box["height"] / 2, steps=8)
    page.mouse.up()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        titles = [t for t in page.evaluate(TITLES) if t.startswith("Equilibrium set at Ω")]
        if any("216.4" not in t for t in titles):
            break
        time.sleep(0.1)
    else:
        pytest.fail("dragging the slider did not change the map")
    assert errors == []
    page.close()


def test_a_bad_value_shows_a_message_and_the_page_keeps_working(server, browser):
    page, errors = _open(browser, server)
    field = page.locator("input").first
    field.fill("-5")
    field.press("Enter")
    page.wait_for_selector("text=Invalid input", timeout=30000)
    field.fill("230")
    field.press("Enter")
    wait_for_title(page, "Equilibrium set at Ω = 230 rad/s")
    assert errors == []
    page.close()


def test_downloads_give_the_parameters_and_the_map_data_and_load_back(server, browser, tmp_path):
    import tomllib

    page, errors = _open(browser, server)
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s")
    with page.expect_download(timeout=30000) as info:
        page.get_by_text("Download parameters (TOML)").first.click()
    toml_path = tmp_path / "parameters.toml"
    info.value.save_as(toml_path)
    data = tomllib.loads(toml_path.read_text())
    assert data["model"] == "friction" and data["parameters"]["omega"] == 216.4
    with page.expect_download(timeout=30000) as info:
        page.get_by_text("Download map data (CSV)").first.click()
    csv_path = tmp_path / "map.csv"
    info.value.save_as(csv_path)
    lines = csv_path.read_text().splitlines()
    assert lines[0] == "beta1,beta2,in_set,amplitude" and len(lines) == 1 + 256 * 256
    # The downloaded file, edited, loads back: the map of its speed; a broken one says why.
    toml_path.write_text(toml_path.read_text().replace("omega = 216.4", "omega = 251.5"))
    page.locator("input[type=file]").first.set_input_files(toml_path)
    wait_for_title(page, "Equilibrium set at Ω = 251.5 rad/s")
    assert page.locator("input").first.input_value() == "251.5"
    broken = tmp_path / "broken.toml"  # (the same file chosen again is no change)
    broken.write_text(toml_path.read_text().replace("omega = 251.5", "omega = -1.0"))
    page.locator("input[type=file]").first.set_input_files(broken)
    page.wait_for_selector("text=parameter 'omega' must be > 0", timeout=30000)
    assert errors == []
    page.close()


WHIRL_ROWS = (
    "() => Array.from(Bokeh.documents[0].all_models)"
    ".filter(m => m.constructor.__name__ == 'ColumnDataSource'"
    " && m.columns().includes('whirl') && m.columns().includes('t'))"
    ".map(m => m.get_length())"
)


def _set_t_end(page, seconds: float) -> None:
    field = page.get_by_label("t_end, simulated time of the responses", exact=False)
    field.fill(f"{seconds:g}")
    field.press("Enter")


def _run_responses(page) -> None:
    page.get_by_text("Run the time responses").first.click()


def test_a_time_response_appears_and_grows(server, browser):
    page, errors = _open(browser, server)
    _shaft_tab(page)
    wait_for_title(page, "Campbell diagram (balls locked at rest)", timeout=60)
    # A run no other test computes (no cache). 4 s of it stream in a dozen blocks or more
    # here (8 s, once, took half a minute in the server); the rows are 2001 either way.
    _set_t_end(page, 4)
    _run_responses(page)
    sizes: list[int] = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        rows = page.evaluate(WHIRL_ROWS)
        assert len(rows) == 6  # rs1, rb1, rim1 with and without balls
        if rows[0] and (not sizes or rows[0] != sizes[-1]):
            sizes.append(rows[0])
        if rows[0] == 2 * 2001:  # 2000 samples over the run, each line through min and max
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"the response did not reach t_end = 4 s; rows seen: {sizes}")
    assert len(sizes) >= 3 and sizes == sorted(sizes)  # it grew in steps
    wait_for_title(page, "Whirl radii over time: at t = 4 s")
    page.wait_for_selector("text=target function with balls", timeout=30000)
    assert errors == []
    page.close()


def test_a_long_run_in_one_session_does_not_block_another(server, browser):
    busy, busy_errors = _open(browser, server)
    page, errors = _open(browser, server)  # open before the run starts: the run is brief
    _shaft_tab(busy)
    # the tab's own first computations done: only the long run competes with the other page
    wait_for_title(busy, "Stability of the balanced state over speed", timeout=60)
    wait_for_title(busy, "Campbell diagram", timeout=60)
    _set_t_end(busy, 20)  # seconds of computation on a worker thread
    _run_responses(busy)
    try:
        # Each new speed's map arrives while the run goes on (its streamed plots once held
        # the event loop that all sessions share: a map waited 30 s for the run to end).
        field = page.locator("input").first
        for speed in ("260", "261", "262", "263"):
            start = time.monotonic()
            field.fill(speed)
            field.press("Enter")
            wait_for_title(page, f"Equilibrium set at Ω = {speed} rad/s", timeout=10)
            assert time.monotonic() - start < 10
        assert busy.evaluate(WHIRL_ROWS)[0] < 2 * 2001  # the long run was still going
    finally:
        _set_t_end(busy, 0.2)  # supersedes the long run
    assert errors == [] and busy_errors == []
    page.close()
    busy.close()


def test_a_stick_slip_run_appears_and_a_bad_model_parameter_shows_a_message(
    server, browser, tmp_path
):
    page, errors = _open(browser, server)
    # 0.5 s instead of the default 3 s (~25 s of computation in the server): the typed
    # t_max must reach the run, whose title says where it ended.
    field = page.get_by_label("t_max, longest simulated time (s, at most", exact=False)
    assert field.input_value() == "3"
    field.fill("0.5")
    field.press("Enter")
    page.get_by_text("Simulate stick-slip").first.click()
    # A few seconds alone; once over 60 s in CI beside the suite's other process (no cause
    # found: a failing wait quotes the server's log).
    titles = wait_for_title(page, "Stick-slip run 1 at Ω = 216.4 rad/s", timeout=120)
    assert any("still slipping at t = 0.5 s" in t for t in titles), titles
    with page.expect_download(timeout=30000) as info:  # enabled once the run is there
        page.get_by_text("Download the run (CSV)").first.click()
    csv_path = tmp_path / "run.csv"
    info.value.save_as(csv_path)
    header = csv_path.read_text().splitlines()[0]
    assert header == "t,x,y,beta1,beta2,stick1,stick2,omega"
    page.get_by_text("Model parameters").first.click()  # the card opens
    field = page.get_by_label("table_mass (kg)", exact=False)
    field.fill("-1")
    field.press("Enter")
    page.wait_for_selector("text=parameter 'table_mass' must be > 0", timeout=30000)
    page.get_by_text("Reset to preset").first.click()
    page.wait_for_selector("text=parameter 'table_mass'", state="hidden", timeout=30000)
    assert field.input_value() == "0.324"
    assert errors == []
    page.close()


# -- the page's layout at the widths of a laptop to a wide screen (issue 14) -----------------

#: Whether the dry-friction tab fits an 800 px window. Its layout (app/friction_section.py:
#: the map 680 px wide beside a 280 px column, rows of fixed widths) makes the tabs at least
#: 960 px wide, which clips both tabs beside the 340 px sidebar. True once it stretches.
FRICTION_TAB_FITS_800 = True

#: What sticks out of the window: the page's and its main area's scroll widths, and every
#: plot, canvas, text, table and input (shadow roots included) not inside [0, innerWidth].


#: The box (left, top, width, height; px in the window) of the plot whose title has the text.
PLOT_BOX = """
(fragment) => {
  const fig = Array.from(Bokeh.documents[0].all_models).find(
    (m) => m.title && m.title.text && m.title.text.includes(fragment));
  const r = Bokeh.index.find_one(fig).el.getBoundingClientRect();
  return [r.left, r.top, r.width, r.height];
}
"""


def _open_at(browser, url, width: int, tab: str):
    page, errors = open_page(browser, url, width)
    if tab == "shaft":
        _shaft_tab(page)
        for title in ("over speed ω", "held by friction", "Campbell diagram", "Mode shapes"):
            wait_for_title(page, title, timeout=60)
    page.wait_for_timeout(500)  # the last layout pass
    return page, errors


@pytest.mark.parametrize("tab", ["friction", "shaft"])
@pytest.mark.parametrize(
    "width",
    [
        pytest.param(
            800,
            marks=pytest.mark.xfail(
                not FRICTION_TAB_FITS_800,
                reason="the dry-friction tab's fixed widths make the tabs 960 px wide",
                strict=True,
            ),
        ),
        1400,
        2000,
    ],
)
def test_the_page_fits_the_window(server, browser, width, tab):
    """Nothing is wider than the window or clipped by it, from 800 to 2000 px: no
    horizontal scrolling of the page or its main area, every plot and text inside."""
    page, errors = _open_at(browser, server, width, tab)
    fit = page.evaluate(OUTSIDE)
    assert fit["page"] <= width and fit["main"] <= fit["main_width"], fit
    assert fit["outside"] == [], fit
    assert errors == []
    page.close()


@pytest.mark.parametrize(("width", "beside"), [(800, False), (1400, False), (2000, True)])
def test_the_friction_map_stands_beside_or_below_the_stability_diagram(
    server, browser, width, beside
):
    """The (β1, β2) map of balancer 1 is drawn whole beside the stability diagram where
    the window has room for both, else below it (and below the inputs, at 800 px)."""
    page, errors = _open_at(browser, server, width, "shaft")
    left, top, w, h = page.evaluate(PLOT_BOX, "held by friction")
    d_left, d_top, d_w, d_h = page.evaluate(PLOT_BOX, "Stability of the balanced state:")
    assert w >= 290 and h >= 290  # drawn, at a readable size
    if beside:
        assert left >= d_left + d_w and abs(top - d_top) < 30
    else:
        assert top >= d_top + d_h and left < d_left + d_w
    assert left >= 0
    if FRICTION_TAB_FITS_800 or width > 800:  # else the tabs are wider than the window
        assert left + w <= width
    assert errors == []
    page.close()


def test_the_friction_coefficient_redraws_the_shaft_friction_map(server, browser):
    """A μ typed into the shaft tab's slider (Enter, as a release sends) redraws the
    (β1, β2) map at that μ; μ = 0 says that only the balanced state holds the balls."""
    page, errors = _open(browser, server)
    _shaft_tab(page)
    wait_for_title(page, "held by friction: ω = 300 rad/s, μ = 0.01", timeout=60)
    field = page.locator(".shaft-mu input").first
    field.fill("0.03")
    field.press("Enter")
    wait_for_title(page, "held by friction: ω = 300 rad/s, μ = 0.03")
    page.wait_for_selector("text=of the (β1, β2) plane", timeout=30000)
    field.fill("0")
    field.press("Enter")
    deadline = time.monotonic() + 30
    while not any(t.endswith("μ = 0") for t in page.evaluate(TITLES)):
        assert time.monotonic() < deadline, page.evaluate(TITLES)
        time.sleep(0.1)
    page.wait_for_selector("text=μ = 0: no friction.", timeout=30000)
    assert errors == []
    page.close()


def test_a_new_speed_on_the_shaft_tab_does_not_lay_out_the_page_again(server, browser):
    """A new ω redraws the stability diagrams, the summary, the (β1, β2) map and the shapes
    in place: BokehJS lays out no part of the page again (on the shaft tab, whose plots
    stretch, each layout pass took 0.1 to 0.5 s; a progress bar shown or hidden made two)."""
    page, errors = _open_at(browser, server, 1400, "shaft")
    page.evaluate(COUNT_LAYOUTS)
    field = page.locator(".shaft-speed input").first
    field.fill("290")
    field.press("Enter")
    for title in ("ω = 290 rad/s (dashed)", "ω = 290 rad/s, μ", "Mode shapes at ω = 290 rad/s"):
        wait_for_title(page, title)
    page.wait_for_timeout(500)
    assert page.evaluate("() => window.__layouts") == 0
    assert errors == []
    page.close()


# -- the engineer's workflow: a pinned case, downloads named after their case (issue 14) ----

#: The figures in view whose title starts with the text: the labels of their visible legend
#: items and the rows of each of their whirl-radius curves ([label, rows] pairs).
SHOWN_CURVES = """
(fragment) => Array.from(Bokeh.documents[0].all_models)
  .filter((m) => m.title && m.title.text && m.title.text.startsWith(fragment)
    && Bokeh.index.find_one(m))
  .map((fig) => {
    const panels = [...fig.center, ...fig.below, ...fig.right, ...fig.above, ...fig.left];
    const items = [].concat(...panels.filter((p) => p.items).map((p) => p.items));
    return {
      legend: items.filter((i) => i.visible).map((i) => i.label.value),
      curves: fig.renderers
        .filter((r) => r.data_source && r.data_source.columns().includes('whirl'))
        .map((r) => r.data_source.get_length()),
    };
  })
"""


def test_a_pinned_case_stays_beside_the_responses_of_a_new_speed(server, browser):
    """Pin the shaft tab's case, then a new ω: the whirl radii show the new run and the
    pinned one (its curves, and its values in the legend); Unpin removes it."""
    page, errors = _open(browser, server)
    _shaft_tab(page)
    _set_t_end(page, 0.3)
    _run_responses(page)
    page.wait_for_selector("text=target function with balls", timeout=90000)
    page.get_by_text("Pin this case").first.click()
    pinned = "pinned: ω = 300 rad/s,\nD = 3.6 N m s, z = 0.5, 1.5 m"

    def shown(want) -> dict:
        deadline = time.monotonic() + 60
        figures: list = []
        while time.monotonic() < deadline:
            figures = page.evaluate(SHOWN_CURVES, "Whirl radii over time")
            if len(figures) == 1 and want(figures[0]):
                return figures[0]
            time.sleep(0.2)
        pytest.fail(f"the whirl radii do not show what is expected: {figures}")

    shown(lambda fig: pinned in fig["legend"])
    field = page.locator(".shaft-speed input").first
    field.fill("285")
    field.press("Enter")
    wait_for_title(page, "ω = 285 rad/s (dashed)")
    page.wait_for_selector("text=target function with balls", timeout=90000)
    # six curves of the new run (with and without balls), three of the pinned run (with),
    # all over the whole 0.3 s
    rows = page.evaluate(SHOWN_CURVES, "Whirl radii over time")[0]["curves"][-1]
    assert rows > 100
    whirl = shown(lambda fig: fig["curves"] == [rows] * 9)
    assert pinned in whirl["legend"] and "rs1 with balls" in whirl["legend"]
    assert len(whirl["legend"]) == 7  # one entry for the pinned curves
    diagram = page.evaluate(SHOWN_CURVES, "Stability of the balanced state:")
    assert "pinned: D = 3.6 N m s, z = 0.5, 1.5 m" in diagram[0]["legend"]
    page.get_by_text("Unpin").first.click()
    whirl = shown(lambda fig: not any(label.startswith("pinned") for label in fig["legend"]))
    assert whirl["curves"] == [rows] * 6
    assert errors == []
    page.close()


def test_a_download_is_named_after_the_inputs_when_it_is_clicked(server, browser):
    """The suggested file name of a download carries the inputs of its data (in safe
    characters), those at the time of the click."""
    page, errors = _open(browser, server)
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s")
    for speed, name in (
        ("216.4", "equilibrium-set_Omega-216.4_mu-0.00275.csv"),
        ("247.5", "equilibrium-set_Omega-247.5_mu-0.00275.csv"),
    ):
        if speed != "216.4":
            field = page.locator("input").first
            field.fill(speed)
            field.press("Enter")
            wait_for_title(page, f"Equilibrium set at Ω = {speed} rad/s")
        with page.expect_download(timeout=30000) as info:
            page.get_by_text("Download map data (CSV)").first.click()
        assert info.value.suggested_filename == name
    with page.expect_download(timeout=30000) as info:
        page.get_by_text("Download parameters (TOML)").first.click()
    assert info.value.suggested_filename == (
        "friction-parameters_Omega-247.5_mu-0.00275_c-1e-05.toml"
    )
    assert errors == []
    page.close()


# -- progress and loading (issue 14) ---------------------------------------------------------


def test_the_shaft_tab_shows_a_loading_message_until_its_section_is_built(server, browser):
    """On first opening, the shaft's tab shows a spinner and "Loading the flexible-shaft
    section…" while its section is built (seconds), before any of its plots; the section
    then takes its place."""
    page, errors = _open(browser, server)
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s")
    page.get_by_text("Flexible shaft (paper 000)").first.click()
    message = page.get_by_text("Loading the flexible-shaft section…")
    message.wait_for(state="visible", timeout=10000)
    assert not any("Stability of the balanced state" in t for t in page.evaluate(TITLES))
    assert page.locator(".loading .spinner").first.is_visible()
    wait_for_title(page, "Stability of the balanced state", timeout=120)
    message.wait_for(state="detached", timeout=30000)
    assert errors == []
    page.close()


#: The text of the progress lines in view (in their components' shadow roots).
PROGRESS_LINES = """
() => {
  const lines = [];
  const walk = (root) => {
    for (const el of root.querySelectorAll('*')) {
      if (el.shadowRoot) { walk(el.shadowRoot); }
    }
    for (const el of root.querySelectorAll('div')) {
      const text = el.textContent;
      if (el.children.length == 0 && / elapsed$| left$|estimating…$/.test(text)) {
        lines.push(text);
      }
    }
  };
  walk(document);
  return lines;
}
"""


#: Where the main area's content starts in the window (px): its box less its scroll.
MAIN_ORIGIN = """
() => {
  const main = document.getElementById('main'), r = main.getBoundingClientRect();
  return [r.left - main.scrollLeft, r.top - main.scrollTop];
}
"""


def test_a_friction_run_does_not_move_what_is_below_its_progress(server, browser):
    """While the basin map runs, its bar and a line with the percentage done and the time
    left show above its inputs; the inputs and the map above stay where they were before
    it started and after it ends (the bar and the line keep their space)."""
    page, errors = _open(browser, server)
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s")
    page.wait_for_selector("text=Start-up: direct or staged", timeout=30000)
    page.wait_for_timeout(1000)  # the last layout pass
    grid = page.get_by_label("initial angles per ball", exact=False)
    button = page.get_by_text("Map where the balls rest").first

    def boxes() -> list[tuple[float, ...]]:
        """The map's, the grid input's and the button's boxes in the main area's content
        (clicking scrolls the page)."""
        left, top = page.evaluate(MAIN_ORIGIN)
        found = [page.evaluate(PLOT_BOX, "Equilibrium set at Ω")]
        for box in (grid.bounding_box(), button.bounding_box()):
            found.append([box["x"], box["y"], box["width"], box["height"]])
        return [(x - left, y - top, w, h) for x, y, w, h in found]

    before = boxes()
    grid.fill("64")
    grid.press("Enter")
    button.click()
    deadline = time.monotonic() + 60
    while not any(line.startswith("Basin map: ") for line in page.evaluate(PROGRESS_LINES)):
        assert time.monotonic() < deadline, "no progress line of the basin map"
        page.wait_for_timeout(20)
    during = boxes()
    (line,) = [x for x in page.evaluate(PROGRESS_LINES) if x.startswith("Basin map: ")]
    assert " % · " in line, line
    page.wait_for_selector("text=still moving at", timeout=120000)
    page.wait_for_timeout(500)
    after = boxes()
    assert during == before and after == before
    assert not any(x.startswith("Basin map: ") for x in page.evaluate(PROGRESS_LINES))
    assert errors == []
    page.close()
