"""The *Lessons* tab: lesson picker, *Set up*, steps, questions and *Check my answer*.

:func:`build_lesson_view` builds the tab's elements (call it inside the tab's
context) and returns a :class:`LessonView`. The lessons themselves, and the
answers, are pure (:mod:`owpp_dash.content.lessons`); this module only shows them and
reads what the student typed. :func:`apply_setup` puts a lesson's values into a
session's control handles, as a user would; the session then runs its normal
analysis.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import viser

from owpp_dash.content import lessons as ls
from owpp_dash.content import names
from owpp_dash.controls import panel as ct
from owpp_dash.controls import settings
from owpp_dash.controls.number_input import format_number
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

__all__ = ["LessonView", "build_lesson_view", "apply_setup", "setup_values"]

log = logging.getLogger(__name__)

_INTRO = """\
**Guided lessons.** Pick a lesson, press **Set up** (it sets the operating
point, the model options, the controller and the disturbance in the control
panel), follow the steps and answer the questions. *Check my answer* computes
the answer from the model at the lesson's setting.
"""


def _label(choices: dict[str, Any], key: Any) -> str:
    """The dropdown label whose value is ``key``."""
    for label, value in choices.items():
        if value == key:
            return label
    raise ls.LessonError(f"no control choice {key!r}; the choices are {tuple(choices.values())}")


def setup_values(setup: ls.Setup) -> dict[str, Any]:
    """The value (label, for a dropdown) each control takes for ``setup``, by Controls field.

    Sliders appear as ``"slider:Pw"`` etc.; a number field takes its value's
    canonical text (:func:`owpp_dash.controls.panel.set_number`'s). Everything that changes the
    analysis or the runs is set, also what the lesson leaves at its default
    (X3, inverter target, design target ζ, lead-lag design, PSS input, model),
    so that the page reproduces the lesson's setting whatever was there before.
    """
    p0 = pa.DashInputs()
    spec = pr.ControllerSpec()
    vals: dict[str, Any] = {f"slider:{k}": v for k, v in setup.sliders().items()}
    vals.update(
        hvdc=bool(setup.hvdc), frame=_label(ct.FRAME_CHOICES, setup.converter_frame),
        target=_label(ct.TARGET_CHOICES, p0.inverter_target),
        wind=_label(ct.WIND_CHOICES, setup.wind_model), KA=format_number(setup.KA),
        D=format_number(setup.D), X3=format_number(p0.X3), dc_link=_label(ct.DC_LINK_CHOICES, setup.dc_link),
        measure=_label(ct.MEASURE_CHOICES, setup.measure), ctrl_kind=setup.ctrl_kind,
        ctrl_input=names.display(setup.ctrl_input), ctrl_output=names.display(setup.ctrl_output),
        pss_signal=_label(ct.PSS_CHOICES, "omega"), ll_design=_label(ct.DESIGN_CHOICES, spec.design),
        zeta=format_number(spec.zeta), dist=_label(ct.DIST_KEYS, setup.disturbance),
        sim_model=_label(ct.SIM_MODELS, "nonlinear"))
    return vals


def apply_setup(c: ct.Controls, setup: ls.Setup) -> None:
    """Put ``setup``'s values into the control handles (no analysis is requested here)."""
    settings.apply_values(c, setup_values(setup))
    for h in c.custom_disturbance:
        h.visible = False


@dataclass
class LessonView:
    """The Lessons tab's handles (per browser)."""

    picker: viser.GuiDropdownHandle[str]
    setup_button: viser.GuiButtonHandle
    folders: dict[str, Any]
    answers: dict[tuple[str, int], Any]
    verdicts: dict[tuple[str, int], viser.GuiMarkdownHandle]
    checks: dict[tuple[str, int], viser.GuiButtonHandle]
    _on_setup: list[Callable[[ls.Lesson], None]] = field(default_factory=list)

    def current(self) -> ls.Lesson:
        """The lesson chosen in the picker."""
        return next(les for les in ls.LESSONS if les.title == self.picker.value)

    def on_setup(self, fn: Callable[[ls.Lesson], None]) -> None:
        """Call ``fn(lesson)`` when *Set up* is pressed."""
        self._on_setup.append(fn)

    def press_setup(self) -> None:
        """What the *Set up* button does."""
        les = self.current()
        for fn in self._on_setup:
            fn(les)

    def show(self, key: str) -> None:
        """Show only the steps and questions of lesson ``key``."""
        for k, folder in self.folders.items():
            folder.visible = k == key

    def check(self, key: str, i: int) -> ls.Verdict | None:
        """Check the answer typed for question ``i`` of lesson ``key`` and show the verdict."""
        les = ls.lesson(key)
        md = self.verdicts[(key, i)]
        given = str(self.answers[(key, i)].value)
        if given == CHOOSE:
            md.content = "⚠ Choose an answer first."
            return None
        md.content = "_Computing the answer from the model…_"
        try:
            v = ls.check_answer(les.questions[i], les.setup, given)
        except ls.LessonError as exc:
            md.content = f"⚠ {exc}"
            return None
        except ValueError:      # the model refused the lesson's setting: details to the log
            log.exception("lesson %s question %d could not be answered", key, i)
            md.content = "⚠ The model could not compute this answer at the lesson's setting."
            return None
        md.content = ("✅ " if v.correct else "❌ ") + v.message
        return v


CHOOSE = "— choose an answer —"
"""The dropdowns' neutral first entry: the page never shows an answer before it is chosen."""


def _questions(gui: viser.GuiApi, les: ls.Lesson, view: dict[str, dict]) -> None:
    for i, q in enumerate(les.questions):
        gui.add_markdown(f"**Q{i + 1}.** {q.text}")
        if q.kind == "choice":
            h = gui.add_dropdown("Answer", (CHOOSE, *q.choices), initial_value=CHOOSE)
        else:
            h = gui.add_text("Answer (number)", "")
        view["answers"][(les.key, i)] = h
        view["checks"][(les.key, i)] = gui.add_button("Check my answer", icon=viser.Icon.CHECK)
        view["verdicts"][(les.key, i)] = gui.add_markdown("")


def build_lesson_view(gui: viser.GuiApi) -> LessonView:
    """Build the Lessons tab's content (call inside the tab) and wire its own buttons."""
    gui.add_markdown(_INTRO)
    picker = gui.add_dropdown("Lesson", tuple(les.title for les in ls.LESSONS))
    setup_button = gui.add_button("Set up", icon=viser.Icon.PLAYER_PLAY,
                                  hint="Set the control panel to this lesson's setting")
    parts: dict[str, dict] = {"answers": {}, "checks": {}, "verdicts": {}}
    folders = {}
    for n, les in enumerate(ls.LESSONS):
        folders[les.key] = gui.add_folder(les.title, visible=n == 0)
        with folders[les.key]:
            gui.add_markdown("\n".join(f"{k + 1}. {s}" for k, s in enumerate(les.steps)))
            _questions(gui, les, parts)
    view = LessonView(picker=picker, setup_button=setup_button, folders=folders, **parts)
    picker.on_update(lambda _e: view.show(view.current().key))
    setup_button.on_click(lambda _e: view.press_setup())
    for (key, i), button in view.checks.items():
        button.on_click(lambda _e, key=key, i=i: view.check(key, i))
    return view
