"""Guided lessons: pure data and pure check functions (no viser).

Each :class:`Lesson` has a title, a one-click :class:`Setup` (values of the
dashboard's existing controls, as plain keys, not labels), a few steps and
:class:`Question`\\ s. A question's expected answer is never stored: its
``answer`` function computes it from the model at the lesson's setup (through
:func:`owpp_dash.pipeline.analysis.analyse` and :mod:`owpp_model`), so the lesson cannot
go stale when the model changes. :func:`check_answer` compares what a student
gave with the computed answer. ``tests/test_lessons.py`` runs every setup and
checks every claim the texts make.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

import owpp_model as om
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

__all__ = ["Setup", "Question", "Lesson", "Verdict", "LESSONS", "LessonError", "check_answer",
           "analysis_of", "zero_inputs", "em_zeta", "itae_by_kind", "limit_run", "lesson"]

OMEGA0 = 2.0 * math.pi * om.SystemParams().f0
"""Nominal angular frequency, rad/s (Δω in pu is dδ/dt divided by it)."""


class LessonError(ValueError):
    """A lesson key or an answer that cannot be checked (the message says which)."""


@dataclass(frozen=True)
class Setup:
    """The values a lesson's *Set up* puts into the dashboard's controls.

    Attributes
    ----------
    preset : {"light", "heavy"}
        Table 1 point for Pw, Qw, P, Vt; ``overrides`` may then replace some.
    overrides : tuple of (str, float)
        Slider values (pu) replacing the preset's, e.g. ``(("Pw", 0.0),)``.
    hvdc, converter_frame, wind_model, KA, D, dc_link
        As in :class:`owpp_dash.pipeline.analysis.DashInputs`.
    measure : {"paper", "geometric", "residue"}
        The analysis display's measure.
    ctrl_kind, ctrl_input, ctrl_output : str
        The damping controller and its pair.
    disturbance : str
        A key of :data:`owpp_dash.pipeline.runs.DISTURBANCES` (not "custom").
    """

    preset: str = "light"
    overrides: tuple[tuple[str, float], ...] = ()
    hvdc: bool = True
    converter_frame: str = "machine"
    wind_model: str = "constant_power"
    KA: float = om.SystemParams().KA
    D: float = om.SystemParams().D
    dc_link: str = "paper"
    measure: str = "paper"
    ctrl_kind: str = "lead-lag"
    ctrl_input: str = "M2"
    ctrl_output: str = "delta"
    disturbance: str = "paper_nonlinear_heavy"

    def sliders(self) -> dict[str, float]:
        """Pw, Qw, P, Vt (pu) of this setup."""
        cond = pa.PRESETS[self.preset]
        out = {k: float(getattr(cond, k)) for k in ("Pw", "Qw", "P", "Vt")}
        out.update({k: float(v) for k, v in self.overrides})
        return out

    def inputs(self, **changes: object) -> pa.DashInputs:
        """The analysis inputs of this setup (``changes`` replace fields of DashInputs)."""
        d = pa.DashInputs(**self.sliders(), hvdc=self.hvdc, converter_frame=self.converter_frame,
                          wind_model=self.wind_model, KA=self.KA, D=self.D, dc_link=self.dc_link)
        return dataclasses.replace(d, **changes)  # type: ignore[arg-type]

    def controller(self, kind: str | None = None) -> pr.ControllerSpec:
        """The controller spec of this setup (a PSS acts on Upss from Δω)."""
        kind = kind or self.ctrl_kind
        if kind == "PSS":
            return pr.ControllerSpec(kind="PSS", input="Upss", output="omega")
        return pr.ControllerSpec(kind=kind, input=self.ctrl_input, output=self.ctrl_output)


Answer = str | float


@dataclass(frozen=True)
class Question:
    """One question; its answer is computed, never stored.

    Attributes
    ----------
    text : str
    kind : {"choice", "number"}
    answer : callable
        ``answer(setup) -> str`` (one of ``choices``) or ``-> float``.
    choices : tuple of str
        The options of a multiple-choice question.
    tol : float
        Accepted absolute error of a number answer.
    why : str
        Shown with the verdict.
    """

    text: str
    kind: Literal["choice", "number"]
    answer: Callable[[Setup], Answer]
    choices: tuple[str, ...] = ()
    tol: float = 0.0
    why: str = ""


@dataclass(frozen=True)
class Lesson:
    """A short guided exercise."""

    key: str
    title: str
    setup: Setup
    steps: tuple[str, ...]
    questions: tuple[Question, ...] = field(default=())


@dataclass(frozen=True)
class Verdict:
    """The result of checking one answer."""

    correct: bool
    expected: Answer
    message: str


# ---------------------------------------------------------------- model facts
@functools.lru_cache(maxsize=64)
def analysis_of(inputs: pa.DashInputs) -> pa.Analysis:
    """The dashboard's analysis of ``inputs`` (raises LessonError when infeasible)."""
    a = pa.analyse(inputs)
    if not isinstance(a, pa.Analysis):
        raise LessonError(f"the lesson's setting has no analysis: {a.text()}")
    return a


def em_zeta(inputs: pa.DashInputs) -> float:
    """Damping ratio of the EM mode at ``inputs``."""
    m = analysis_of(inputs).modes
    return float(m.damping[m.em_index])


def zero_inputs(inputs: pa.DashInputs, rel: float = 1e-6) -> tuple[str, ...]:
    """Inputs whose residue with every output is zero (cannot move the EM mode)."""
    m = analysis_of(inputs).measures
    R = np.abs(m.residues)
    return tuple(name for i, name in enumerate(m.inputs) if R[:, i].max() <= rel * R.max())


def _obs(inputs: pa.DashInputs, which: str) -> dict[str, float]:
    m = analysis_of(inputs).measures
    vals = m.obs_geom if which == "geometric" else m.observability
    return dict(zip(m.outputs, (float(v) for v in vals), strict=True))


@functools.lru_cache(maxsize=8)
def _run(setup: Setup, kind: str) -> pr.RunRecord:
    a = analysis_of(setup.inputs())
    spec = setup.controller(kind)
    ctrl = pr.make_controller(spec, a)
    res = pr.run_simulation(a, pr.DisturbanceSpec(preset=setup.disturbance), ctrl)
    return pr.RunRecord(spec=spec, t=res.t, y=res.y, status=res.status, message="",
                        metrics=dict(res.metrics), history={})


def itae_by_kind(setup: Setup) -> dict[str, tuple[str, float]]:
    """Status and ITAE of Δω (pu·s²) of each controller kind on the setup's disturbance.

    Four nonlinear simulations (none, PSS, lead-lag, neural), cached; the ITAE
    is NaN for a run that slipped a pole (the simulator gives no metrics then).
    """
    return {k: (_run(setup, k).status, float(_run(setup, k).metrics.get("itae_omega", math.nan)))
            for k in pr.CONTROLLER_KINDS}


def limit_run(setup: Setup) -> pr.RunRecord:
    """The setup's controller run on its disturbance (cached)."""
    return _run(setup, setup.ctrl_kind)


def up_headroom(setup: Setup) -> float:
    """How far the setup's control input can move up from its operating value."""
    return float(om.actuators.headroom(analysis_of(setup.inputs()).op, setup.ctrl_input)[1])


# --------------------------------------------------------------- answer funcs
def _choice_by_set(choices: dict[str, frozenset[str]], names: tuple[str, ...]) -> str:
    for label, s in choices.items():
        if s == frozenset(names):
            return label
    raise LessonError(f"no choice matches the model's answer {names}")


_ZERO_CP = {"M1, δ1 and Qw": frozenset({"M1", "delta1", "Qw"}),
            "M2 and δ2": frozenset({"M2", "delta2"}),
            "Pw and Upss": frozenset({"Pw", "Upss"}),
            "none of them": frozenset()}
_ZERO_CI = {"δ1 only": frozenset({"delta1"}), "M1 only": frozenset({"M1"}),
            "Qw only": frozenset({"Qw"}), "none of them": frozenset(),
            "M1, δ1 and Qw": frozenset({"M1", "delta1", "Qw"})}


def _ratio_delta_omega(s: Setup) -> float:
    o = _obs(s.inputs(), "geometric")
    return o["delta"] / o["omega"]


_RATIO_CHOICES: dict[str, Callable[[Setup], float]] = {
    "ω0 / |λ_EM|": lambda s: OMEGA0 / abs(analysis_of(s.inputs()).em),
    "180/π (radians vs degrees)": lambda s: 180.0 / math.pi,
    "|λ_EM| (1/s)": lambda s: abs(analysis_of(s.inputs()).em),
    "1 (they are equally observable)": lambda s: 1.0,
}


def _ratio_choice(s: Setup) -> str:
    r = _ratio_delta_omega(s)
    return min(_RATIO_CHOICES, key=lambda k: abs(math.log(r / _RATIO_CHOICES[k](s))))


def _better_damped(s: Setup) -> str:
    z0, z9 = em_zeta(s.inputs(Pw=0.0)), em_zeta(s.inputs(Pw=0.9))
    return "less damped" if z9 < z0 else "better damped"


def _lowest_itae(s: Setup) -> str:
    runs = itae_by_kind(s)
    ok = {k: v for k, (st, v) in runs.items() if st == "ok"}
    return min(ok, key=ok.__getitem__) if ok else "none keeps synchronism"


def _none_status(s: Setup) -> str:
    return "it slips a pole" if itae_by_kind(s)["none"][0] == "pole_slip" else "it stays in step"


def _applied_within(s: Setup) -> str:
    u = limit_run(s).y["u"]
    return ("never above the headroom" if float(np.max(u)) <= up_headroom(s) + 1e-9
            else "sometimes above the headroom")


# -------------------------------------------------------------------- lessons
_LIGHT = Setup()
_HEAVY = Setup(preset="heavy")

LESSONS: tuple[Lesson, ...] = (
    Lesson(
        key="zero", title="1. Why Qw shows zero controllability",
        setup=_LIGHT,
        steps=(
            "Open the *Selection* tab and look at the controllability bars of the EM mode.",
            "With lossless converters and a constant-power wind farm, the power entering "
            "the DC link is exactly Pw whatever the rectifier side does.",
            "Now choose *voltage-dependent (const. impedance)* in the *Model* tab under *Wind "
            "farm model* and look at the bars again.",
        ),
        questions=(
            Question("With the constant-power farm, which inputs cannot move the EM mode at "
                     "all?", "choice", lambda s: _choice_by_set(_ZERO_CP, zero_inputs(s.inputs())),
                     tuple(_ZERO_CP),
                     why="their residue with every output is zero: the rectifier side cannot "
                         "reach the generator"),
            Question("With the voltage-dependent farm, which of M1, δ1, Qw still cannot move "
                     "the mode?", "choice",
                     lambda s: _choice_by_set(
                         _ZERO_CI, tuple(n for n in zero_inputs(
                             s.inputs(wind_model="constant_impedance"))
                             if n in ("M1", "delta1", "Qw"))),
                     tuple(_ZERO_CI),
                     why="δ1 only turns the whole island's angle; the farm's power depends on "
                         "|V1| alone"),
        )),
    Lesson(
        key="pw", title="2. The EM mode as the wind power rises",
        setup=Setup(overrides=(("Pw", 0.0),)),
        steps=(
            "The status line at the top of the control panel gives ζ of the EM mode in %; "
            "the *Modes* tab circles the mode on the eigenvalue map.",
            "Note ζ at Pw = 0, then move the Pw slider to 0.9 (the light point) and note ζ "
            "again.",
        ),
        questions=(
            Question("ζ of the EM mode at Pw = 0, in % (as the status line shows it)?", "number",
                     lambda s: 100.0 * em_zeta(s.inputs(Pw=0.0)), tol=0.015,
                     why="read it in the status line"),
            Question("ζ of the EM mode at Pw = 0.9, in %?", "number",
                     lambda s: 100.0 * em_zeta(s.inputs(Pw=0.9)), tol=0.015),
            Question("As Pw rises from 0 to 0.9, the EM mode becomes…", "choice",
                     _better_damped, ("better damped", "less damped")),
        )),
    Lesson(
        key="units", title="3. Why δ is more observable than ω (and what units do)",
        setup=Setup(measure="geometric"),
        steps=(
            "The measure is set to the scale-aware one (eigenvector angle). Open the "
            "*Selection* tab and compare the observability of δ and ω.",
            "δ is in rad and Δω in pu: Δω = (dδ/dt)/ω0, so along the mode |Δω| = |λ|/ω0 · |Δδ|.",
            "Switch *Bar measure* (Model tab) back to *PBH σ_min (paper)*: the ranking "
            "of δ above ω stays, but σ_min would change if ω were measured in rad/s (docs/selection.md).",
        ),
        questions=(
            Question("Scale-aware observability of δ divided by that of ω (within 2 %)?",
                     "number", _ratio_delta_omega, tol=0.0,
                     why="the ratio of the two bars"),
            Question("That ratio equals…", "choice", _ratio_choice, tuple(_RATIO_CHOICES),
                     why="ω0 = 2π·50 rad/s over the mode's |λ| of a few rad/s"),
        )),
    Lesson(
        key="itae", title="4. Lead-lag vs neural vs PSS after the paper's fault",
        setup=_HEAVY,
        steps=(
            "The heavy point and the paper's disturbance (ΔPm step, then a 7-cycle fault at "
            "the infinite bus at 10 s) are set.",
            "Press *Compare all* and wait until the four runs have finished.",
            "Read the *Metrics* table in the *Simulation* tab (lower ITAE is better).",
        ),
        questions=(
            Question("Without a controller…", "choice", _none_status,
                     ("it slips a pole", "it stays in step")),
            Question("Which controller gives the lowest ITAE of Δω?", "choice", _lowest_itae,
                     (*pr.CONTROLLER_KINDS, "none keeps synchronism")),
        )),
    Lesson(
        key="limit", title="5. What the actuator limit does",
        setup=_HEAVY,
        steps=(
            "The lead-lag acts on M2 from δ at the heavy point; its own limit is ±0.1.",
            "M2 sits close to its maximum 2/√3 at this point: read the headroom below the "
            "controller choice.",
            "Press *Run*; in the u chart the applied signal is solid, the commanded dashed.",
        ),
        questions=(
            Question("How far can M2 move up from its operating value (to 3 decimals)?",
                     "number", up_headroom, tol=0.0015),
            Question("Time at limit of the lead-lag run, in % of the run (±1)?", "number",
                     lambda s: float(limit_run(s).metrics["time_at_limit_pct"]), tol=1.0),
            Question("The applied increment of M2 is…", "choice", _applied_within,
                     ("never above the headroom", "sometimes above the headroom")),
        )),
)
"""The guided lessons, in the order the picker shows them."""


def lesson(key: str) -> Lesson:
    """The lesson of ``key`` (raises LessonError naming the known keys)."""
    for les in LESSONS:
        if les.key == key:
            return les
    raise LessonError(f"no lesson {key!r}; the lessons are {[les.key for les in LESSONS]}")


def _parse_number(given: str) -> float:
    try:
        x = float(str(given).strip().replace("−", "-"))
    except ValueError:
        raise LessonError(f"{given!r} is not a number; type e.g. -0.087 or 1.2e-3") from None
    if not math.isfinite(x):
        raise LessonError(f"{given!r} is not a finite number")
    return x


def check_answer(question: Question, setup: Setup, given: str) -> Verdict:
    """Compare a student's answer with the one computed from the model.

    Parameters
    ----------
    question : Question
    setup : Setup
        The lesson's setup (the answer is computed there).
    given : str
        A choice's label, or a number as typed ("−0.087", "1.2e-3").

    Returns
    -------
    Verdict

    Raises
    ------
    LessonError
        For a number that does not parse or a choice that is not offered.
    """
    expected = question.answer(setup)
    why = f" ({question.why})" if question.why else ""
    if question.kind == "choice":
        if given not in question.choices:
            raise LessonError(f"{given!r} is not one of the choices {question.choices}")
        ok = given == expected
        return Verdict(ok, expected, ("Correct" if ok else f"Not quite: it is {expected}") + why)
    x, e = _parse_number(given), float(expected)
    tol = question.tol or 0.02 * abs(e)
    ok = abs(x - e) <= tol
    msg = (f"Correct: the model gives {e:.4g}" if ok
           else f"Not quite: the model gives {e:.4g} (you gave {x:.4g}, within ±{tol:.2g})")
    return Verdict(ok, e, msg + why)
