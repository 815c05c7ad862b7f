"""The teaching presets (``assets/presets/lesson-*.toml``) and the page's guided start.

Each lesson shows one effect; its test checks the effect against the core, so that a
lesson whose preset no longer shows it fails here. The browser tests at the end open the
page, choose lessons from the guide and check that the right tab opens with the lesson's
parameters and paragraph (they skip without chromium, as tests/test_browser.py does).
"""

from __future__ import annotations

import numpy as np
import panel as pn
import pytest
from browser_session import OUTSIDE, browser_only, open_page, wait_for_title

from autobalancer.app.background import cancel_all
from autobalancer.app.cache import REST_T_MAX
from autobalancer.app.lessons import BUTTON_COLOUR, LESSONS
from autobalancer.app.page import FRICTION_TAB, SHAFT_TAB, create_app
from autobalancer.app.section import help_text
from autobalancer.friction import equilibrium_set_map
from autobalancer.friction.simulation import random_initial_conditions, simulate
from autobalancer.presets import available, load, views
from autobalancer.shaft import stability
from autobalancer.shaft.equilibria import balanced_equilibrium, find_equilibria
from autobalancer.shaft.modal import natural_frequencies
from autobalancer.shaft.params import ShaftParams
from autobalancer.shaft.response import compare_responses
from autobalancer.views.figures import target_function_mm2

#: The speeds of the page's stability diagram, rad/s (the default preset's views: 10 to
#: 330 rad/s, 161 speeds).
_START, _STOP, _COUNT = views("flexible-shaft")["speeds"]
DIAGRAM_SPEEDS = np.linspace(_START, _STOP, _COUNT)


def _lesson(name: str) -> ShaftParams:
    return load(f"lesson-{name}").params


def _without_balls_mm2(params: ShaftParams) -> float:
    """Target function rs1² + rb1² + rim1² of the rotor without balls, mm²."""
    return find_equilibria(params, balls=False).equilibria[0].target_function_mm2


def test_every_lesson_is_a_shipped_preset_with_a_paragraph():
    """The guide lists the five lessons, each a shipped preset with a title of its own and
    a paragraph that names no file or paper section a student cannot open."""
    assert sorted(lesson.preset for lesson in LESSONS) == sorted(
        name for name in available() if name.startswith("lesson-")
    )
    assert len(LESSONS) == 5
    for lesson in LESSONS:
        preset = load(lesson.preset)
        assert preset.title.startswith("Lesson: ") and preset.title != lesson.preset
        text = help_text(lesson.preset)
        assert len(text.split()) > 60
        assert "docs/" not in text and ".md" not in text and "Sec." not in text


def test_lesson_above_critical_balances_the_shaft():
    """ω = 150 rad/s, above the first (bounce, 52.5 rad/s) and the second (rocking,
    106 rad/s) critical speeds: the balanced state is stable and the rotor whirls far less
    with the balls (29.6 mm²) than without (240 mm²)."""
    p = _lesson("above-critical")
    assert p == load("flexible-shaft").params.replace(omega=150.0)  # only ω changed
    w = natural_frequencies(p)
    assert p.omega > 1.2 * w[3]  # above both pairs of critical speeds (x and y)
    balanced = balanced_equilibrium(p)
    assert balanced is not None and balanced.stable and balanced.max_real_eigenvalue < -0.1
    assert balanced.target_function_mm2 < 0.2 * _without_balls_mm2(p)


def test_lesson_below_critical_makes_it_worse():
    """ω = 40 rad/s, below the first critical speed (52.5 rad/s): a balanced state exists
    but is unstable; the balls rest on the heavy side, where the rotor whirls more than
    without them (1757 against 299 mm²)."""
    p = _lesson("below-critical")
    assert p == load("flexible-shaft").params.replace(omega=40.0)
    assert p.omega < 0.9 * natural_frequencies(p)[0]
    found = find_equilibria(p).equilibria
    assert all(not e.stable for e in found if e.kind == "balanced")
    stable = [e.target_function_mm2 for e in found if e.stable]
    assert stable and min(stable) > 2.0 * _without_balls_mm2(p)


def test_lesson_no_drag_leaves_the_balanced_state_unstable():
    """D = 0 at the speed of lesson-above-critical: the balanced state exists but is
    unstable (max Re λ = +9.3 1/s), at every speed of the page's diagram; the same rotor
    with the preset's drag (3.6 N m s) is stable."""
    p = _lesson("no-drag")
    above = _lesson("above-critical")
    assert p == above.replace(ball_damping=0.0)
    balanced = balanced_equilibrium(p)
    assert balanced is not None and balanced.max_real_eigenvalue > 1.0
    assert balanced_equilibrium(above).stable
    sweep = stability(p, DIAGRAM_SPEEDS)
    assert not sweep.stable.any() and np.isfinite(sweep.max_real_eigenvalue).sum() > 100


def test_lesson_unbalance_plane_balances_completely_over_the_supercritical_range():
    """One balancer at the unbalance's z: from 100 rad/s (above the first critical speed,
    64 rad/s) to the diagram's end (330 rad/s, beyond the second, 220 rad/s) the balanced
    state is stable and the rotor does not whirl at all, while without balls it whirls
    hundreds of mm²; the same balancer moved to z = 0.7 m leaves hundreds of mm²."""
    p = _lesson("unbalance-plane")
    assert p.balancer_z == p.unbalance_z == (1.0,)
    assert p == load("flexible-shaft").params.replace(balancers=1, balancer_z=(1.0,), ball_mass=0.9)
    w1 = natural_frequencies(p)[0]
    speeds = DIAGRAM_SPEEDS[DIAGRAM_SPEEDS >= 100.0]
    assert speeds[0] > 1.5 * w1
    assert stability(p, speeds).stable.all()
    for omega in (120.0, 180.0, 260.0, 330.0):
        at = p.replace(omega=omega)
        balanced = balanced_equilibrium(at)
        assert balanced is not None and balanced.stable
        assert balanced.target_function_mm2 < 1e-6 < 100.0 < _without_balls_mm2(at)
    for omega in (150.0, 300.0):
        away = balanced_equilibrium(p.replace(omega=omega, balancer_z=(0.7,)))
        assert away is not None and away.target_function_mm2 > 100.0


#: The simulated time the shaft lessons tell the student to type into t_end, s.
LESSON_T_END = 10.0


@pytest.mark.parametrize(
    ("name", "low", "high"),
    [
        ("above-critical", 0.0, 0.3),  # 30 against 240 mm²
        ("below-critical", 4.0, np.inf),  # 1700 against 300 mm²: balls on the heavy side
        ("no-drag", 1.0, np.inf),  # 375 against 240 mm²: the balls keep circling
        ("unbalance-plane", 0.0, 1e-4),  # 0.006 against 890 mm²
    ],
)
def test_the_time_responses_the_shaft_lessons_point_to(name, low, high):
    """What each shaft lesson tells the student to see in its time responses after
    10 s: the target function rs1² + rb1² + rim1² with balls, over the one without, from
    ``low`` to ``high``; without drag the balls still circle the race at the end."""
    table = compare_responses(_lesson(name), LESSON_T_END).table
    ratio = target_function_mm2(table) / target_function_mm2(table, "_free")
    assert low < ratio < high
    last_second = np.asarray(table["t"]) > LESSON_T_END - 1.0
    turned = np.ptp(np.asarray(table["phi11"])[last_second])  # rad in the last second
    assert (turned > 2 * np.pi) == (name == "no-drag")


def test_lesson_friction_holds_the_balls_where_they_make_it_worse():
    """μ = 0.01: friction can hold the balls anywhere (the whole plane is in the set), in
    two thirds of it (67 %, against 44 % at the preset's μ) the whirl is larger than
    without balls; the page's 16 random starts all come to rest, 9 of them there."""
    p = load("lesson-friction-worse").params
    preset = load("cd-drive").params
    assert p == preset.replace(mu=0.01)
    lesson_map = equilibrium_set_map(p, 256)
    assert lesson_map.fraction_in_set > 0.99
    assert lesson_map.fraction_worse_than_without > 0.6
    assert lesson_map.fraction_worse_than_without > (
        equilibrium_set_map(preset, 256).fraction_worse_than_without + 0.15
    )
    q0, v0 = random_initial_conditions(p, 16, 0)  # the page's "Where do they come to rest?"
    rests = simulate(p, q0, v0, t_max=REST_T_MAX)
    assert rests.settled.all()
    assert np.mean(rests.amplitude > rests.amplitude_without_abb) >= 0.4


def _preset_select(root) -> pn.widgets.Select:
    """The preset selector in the layout ``root``."""
    (select,) = [w for w in root.select(pn.widgets.Select) if w.label == "preset"]
    return select


def test_the_guide_opens_lessons_and_its_paragraph_follows_the_open_tab():
    """A lesson's button opens its tab (the shaft's built then), sets that tab's preset
    selector to the lesson and shows its paragraph; another preset chosen in the tab hides
    the paragraph, and the other tab shows its own lesson's again."""
    template = create_app(grid=32)
    card, tabs = template.main
    _intro, row, text = card.objects
    buttons = row.objects
    assert not text.visible and not tabs[SHAFT_TAB].objects  # the shaft tab not built yet
    buttons[4].clicks += 1  # lesson 5, dry friction
    friction = _preset_select(template.sidebar[0])
    assert tabs.active == FRICTION_TAB and friction.value == "lesson-friction-worse"
    assert text.visible and "(μ = 0.01)" in text.object
    assert [b.param.values()[BUTTON_COLOUR] for b in buttons] == ["default"] * 4 + ["primary"]
    buttons[0].clicks += 1  # lesson 1, the shaft
    shaft = _preset_select(tabs[SHAFT_TAB])
    assert tabs.active == SHAFT_TAB and shaft.value == "lesson-above-critical"
    assert "lesson-above-critical" in shaft.options and "(ω = 150 rad/s)" in text.object
    shaft.value = "flexible-shaft"  # another preset: no lesson on this tab
    assert not text.visible and all(b.param.values()[BUTTON_COLOUR] == "default" for b in buttons)
    tabs.active = FRICTION_TAB
    assert text.visible and "(μ = 0.01)" in text.object
    cancel_all()  # the shaft section's computations on worker threads


# -- the guided start in a real browser (Debian's chromium driven by Playwright) -----------

#: The open tab's caption.
ACTIVE_TAB = (
    "() => { const t = Array.from(Bokeh.documents[0].all_models)"
    ".find(m => m.constructor.__name__ == 'Tabs'); return t.tabs[t.active].title; }"
)

#: The background and title colours of the plot whose title has the text.
PLOTBUTTON_COLOURS = """
(fragment) => {
  const fig = Array.from(Bokeh.documents[0].all_models).find(
    (m) => m.title && m.title.text && m.title.text.includes(fragment));
  return [fig.background_fill_color, fig.border_fill_color, fig.title.text_color];
}
"""


#: The colour of the page's ground.
PAGEBUTTON_COLOUR = "() => getComputedStyle(document.body).backgroundColor"


def _choose(page, lesson_number: int) -> None:
    """Press the guide's button of lesson ``lesson_number`` (1 to 5)."""
    page.get_by_role("button", name=f"{lesson_number} · ").click()


@browser_only
def test_a_lesson_opens_its_tab_with_its_parameters_and_paragraph(server, browser):
    """Lesson 1 opens the shaft tab (built then) at ω = 150 rad/s with its paragraph; lesson
    5 goes back to the dry-friction tab at μ = 0.01, its paragraph replacing the first;
    back on the shaft tab, lesson 1's paragraph shows again."""
    page, errors = open_page(browser, server)
    assert not page.get_by_text("What it shows:").first.is_visible()  # none chosen yet
    _choose(page, 1)
    wait_for_title(page, "held by friction: ω = 150 rad/s")
    assert page.evaluate(ACTIVE_TAB) == "Flexible shaft (paper 000)"
    first = page.get_by_text("Lesson: balancing above the critical speeds (ω = 150 rad/s)")
    first.wait_for(state="visible", timeout=10000)
    assert page.locator(".shaft-speed input").first.input_value() == "150"
    _choose(page, 5)
    wait_for_title(page, "Equilibrium set at Ω = 216.4 rad/s, μ = 0.01")
    assert page.evaluate(ACTIVE_TAB) == "Dry friction (paper 001)"
    page.get_by_text("Lesson: friction holds the balls where").wait_for(state="visible")
    assert not first.is_visible()
    page.get_by_text("Flexible shaft (paper 000)").first.click()
    first.wait_for(state="visible", timeout=10000)
    assert errors == []
    page.close()


@browser_only
@pytest.mark.parametrize("theme", ["default", "dark"])
@pytest.mark.parametrize("width", [800, 1400, 2000])
def test_a_lesson_fits_the_window_in_either_theme(server, browser, width, theme):
    """With a lesson's paragraph shown nothing is wider than the window, from 800 to
    2000 px, in the light and the dark theme; the page's ground follows the theme, the
    plots keep their white ground and dark titles (readable in both), and the header's
    switch leads to the other theme."""
    page, errors = open_page(browser, f"{server}?theme={theme}", width)
    _choose(page, 4)
    wait_for_title(page, "held by friction: ω = 300 rad/s")
    page.get_by_text("Lesson: a balancer in the plane").wait_for(state="visible")
    page.wait_for_timeout(500)  # the last layout pass
    fit = page.evaluate(OUTSIDE)
    assert fit["page"] <= width and fit["main"] <= fit["main_width"], fit
    assert fit["outside"] == [], fit
    # the page follows the theme; the plots keep their white ground with dark titles
    assert (_lightness(page.evaluate(PAGEBUTTON_COLOUR)) < 0.3) == (theme == "dark")
    for fragment in ("Stability of the balanced state:", "held by friction"):
        background, border, title = page.evaluate(PLOTBUTTON_COLOURS, fragment)
        assert _lightness(background) > 0.9 and _lightness(border) > 0.9
        assert _lightness(title) < 0.3
    switch = page.locator("a.theme-switch")
    dark = theme == "dark"
    assert switch.text_content() == ("Light theme" if dark else "Dark theme")
    assert switch.get_attribute("href") == ("?theme=default" if dark else "?theme=dark")
    assert errors == []
    page.close()


def _lightness(colour: str) -> float:
    """Lightness (0 black to 1 white) of a CSS colour: hex (#rgb, #rrggbb), rgb(r, g, b)
    or the names white and black."""
    text = {"white": "#ffffff", "black": "#000000"}.get(colour, colour)
    if text.startswith("rgb"):
        channels = [float(c) for c in text[text.index("(") + 1 : -1].split(",")[:3]]
    else:
        text = text.lstrip("#")
        if len(text) == 3:
            text = "".join(c * 2 for c in text)
        channels = [int(text[i : i + 2], 16) for i in (0, 2, 4)]
    r, g, b = (c / 255 for c in channels)
    return (max(r, g, b) + min(r, g, b)) / 2
