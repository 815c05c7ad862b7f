"""The page's guided start (issue 14): five lessons for teaching, each a shipped preset
that shows one effect (``assets/presets/lesson-*.toml``) with a paragraph for students
(``app/text/lesson-*.md``, the same name).

:class:`LessonGuide` is a card above the page's tabs, a button per lesson. Choosing one
opens the tab of the lesson's model, loads the lesson into that tab's section through the
section's own preset selector (which lists the lessons too, so that it names what the
tab shows, and *Reset to preset* goes back to the lesson) and shows the lesson's title and
paragraph under the buttons. The paragraph follows the open tab's preset: another preset
chosen there hides it, and it comes back with the tab of a lesson.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import panel as pn

from autobalancer.presets import load

from .section import Section, help_text

__all__ = ["BUTTON_COLOUR", "LESSONS", "Lesson", "LessonGuide"]


@dataclass(frozen=True)
class Lesson:
    """One lesson: its preset's name (also the name of its paragraph's file) and the
    caption of its button."""

    preset: str
    caption: str

    @cached_property
    def model(self) -> str:
        """The model of the lesson's preset (which tab shows it)."""
        return load(self.preset).model

    @cached_property
    def text(self) -> str:
        """The lesson's title (its preset's) and paragraph, as Markdown."""
        return f"#### {load(self.preset).title}\n\n{help_text(self.preset)}"


#: The lessons, in the order the guide lists them.
LESSONS = (
    Lesson("lesson-above-critical", "1 · Balancing above the critical speed"),
    Lesson("lesson-below-critical", "2 · No balancing below it"),
    Lesson("lesson-no-drag", "3 · No balancing without fluid drag"),
    Lesson("lesson-unbalance-plane", "4 · A balancer in the unbalance's plane"),
    Lesson("lesson-friction-worse", "5 · Friction holds the balls where they harm"),
)
_BY_PRESET = {lesson.preset: lesson for lesson in LESSONS}

#: What the card says above its buttons.
INTRO = (
    "Five short lessons, each showing one effect of ball balancers. Choose one: it opens "
    "the right tab with the lesson's parameters and explains what to look at and what to "
    "try next."
)


#: The parameter of a button's colour: ``color`` (Panel >= 1.9 deprecates ``button_type``),
#: else ``button_type``.
BUTTON_COLOUR = "color" if "color" in pn.widgets.Button.param else "button_type"

#: The widest the guide's texts are, px (longer lines are hard to follow).
TEXT_WIDTH = 900

#: The lesson's title: a heading of the same size in either theme.
_HEADING = "h4 { font-size: 1.15em; font-weight: bold; margin: 0.6em 0 0.3em 0; }"


class LessonGuide:
    """The card of lessons above the page's tabs.

    Parameters
    ----------
    tabs : pn.Tabs
        The page's tabs; the paragraph shown is that of the open tab's lesson.
    open_section : callable
        ``open_section(model)`` opens the tab of the model's section (``"friction"``,
        ``"flexible-shaft"``) and returns the section, built first if it was not yet;
        the page passes each section to :meth:`follow` once it is built.

    Attributes
    ----------
    buttons : dict[str, pn.widgets.Button]
        A button per lesson, by preset name; the shown lesson's is highlighted.
    text : pn.pane.Markdown
        The shown lesson's title and paragraph (hidden while the open tab shows none).
    card : pn.Card
        The guide, as the page shows it.
    """

    def __init__(self, tabs: pn.Tabs, open_section: Callable[[str], Section]) -> None:
        self.tabs = tabs
        self._open_section = open_section
        self._sections: dict[int, Section] = {}
        self.buttons = {
            lesson.preset: pn.widgets.Button(label=lesson.caption, **{BUTTON_COLOUR: "default"})
            for lesson in LESSONS
        }
        for name, button in self.buttons.items():
            button.on_click(lambda _event, name=name: self.open(name))
        self.text = pn.pane.Markdown(
            "",
            visible=False,
            sizing_mode="stretch_width",
            max_width=TEXT_WIDTH,
            stylesheets=[_HEADING],
        )
        self.card = pn.Card(
            pn.pane.Markdown(INTRO, sizing_mode="stretch_width", max_width=TEXT_WIDTH),
            pn.FlexBox(*self.buttons.values(), sizing_mode="stretch_width"),
            self.text,
            title="Start here: lessons",
            collapsible=True,
            sizing_mode="stretch_width",
        )
        tabs.param.watch(lambda _event: self._show(), "active")

    def follow(self, section: Section, tab: int) -> None:
        """Show the paragraph of the lesson that ``section`` (in tab number ``tab``) shows,
        whenever that tab is open."""
        self._sections[tab] = section
        section.preset.param.watch(lambda _event: self._show(), "value")
        self._show()

    def open(self, name: str) -> Section:
        """Open the lesson with preset ``name``: its tab, its values in that tab's inputs
        (again if they were changed since) and its paragraph; returns the section."""
        section = self._open_section(_BY_PRESET[name].model)
        if section.preset.value == name:
            section.load_preset(name)
        else:
            section.preset.value = name  # the selector loads the preset
        self._show()
        return section

    def shown(self) -> Lesson | None:
        """The lesson the open tab shows (its section's preset), or None."""
        section = self._sections.get(self.tabs.active)
        return None if section is None else _BY_PRESET.get(section.preset.value)

    def _show(self) -> None:
        lesson = self.shown()
        for name, button in self.buttons.items():
            colour = "primary" if lesson and lesson.preset == name else "default"
            button.param.update({BUTTON_COLOUR: colour})
        if lesson is not None:
            self.text.object = lesson.text
        self.text.visible = lesson is not None
