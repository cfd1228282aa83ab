"""The *Mode & controller* tab: the EM mode's shape, the controller in the loop, the parameters.

:func:`teaching_updates` is pure: from an :class:`~owpp_dash.pipeline.analysis.Analysis`
and the chosen controller (designed once per analysis by
:func:`designed_controller`, in the analysis worker) it computes, with
``owpp_model`` only, the mode shape (:mod:`owpp_model.analysis.mode_shape`), the gain
locus (:mod:`owpp_model.controllers.locus`, 41 gains in one batched eigen call)
and builds the figures and tables (:mod:`owpp_dash.figures.teaching`).
:func:`build_teaching_tab` makes the tab's handles, :class:`TeachingView`
writes an update into them.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

import owpp_model as om
from owpp_dash import figures as fg
from owpp_dash.content import names, texts
from owpp_dash.figures import teaching as ft
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr
from owpp_model.analysis.mode_shape import mode_shape
from owpp_model.controllers.locus import DEFAULT_GAINS, GainLocus, gain_locus
from owpp_model.model.params import PARAM_INFO

__all__ = ["TAB_TITLE", "TeachingUpdate", "TeachingView", "build_teaching_tab", "controller_rows",
           "designed_controller", "params_rows", "teaching_updates"]

TAB_TITLE = "Mode & controller"
LOCUS_TITLE = "Root locus of the EM mode in the controller gain"
NO_LOCUS = {"none": "No controller is chosen: choose a PSS or a lead-lag to see the loop closed.",
            "neural": "The neural controller is not linear time-invariant: it has no closed-loop "
                      "eigenvalues and no root locus. Choose a PSS or a lead-lag to see them."}
"""What the controller side says for a kind that has no linear loop."""
_DEFAULT = om.SystemParams()


@dataclass(frozen=True)
class TeachingUpdate:
    """Everything the tab shows for one analysis and controller (plain data).

    Attributes
    ----------
    figures : dict of str to dict
        ``mode_shape``, ``participation``, ``gain_locus`` plotly specs.
    markdown : dict of str to str
        ``shape``, ``controller``, ``closed_loop``, ``locus``, ``params``.
    locus : GainLocus or None
        None when the chosen controller has no linear loop.
    seconds : float
        Wall time of the computation, s.
    """

    figures: dict[str, dict[str, Any]]
    markdown: dict[str, str]
    locus: GainLocus | None
    seconds: float


def designed_controller(a: pa.Analysis, spec: pr.ControllerSpec) -> tuple[Any, str]:
    """The chosen PSS or lead-lag designed at ``a``, or ``(None, why there is none)``.

    The neural controller is not designed here (it is pre-trained when it
    runs, seconds of work, and has no linear loop).
    """
    if spec.kind in NO_LOCUS:
        return None, NO_LOCUS[spec.kind]
    try:
        return pr.make_controller(spec, a), ""
    except ValueError as exc:
        return None, f"{spec.label()} cannot be designed here: {exc}"


def _fmt(lam: complex) -> str:
    z = float(om.damping_ratio(lam))
    return f"{lam.real:+.3f} ± j{abs(lam.imag):.3f} 1/s (ζ {z:.3f})"


def controller_rows(ctrl: Any, spec: pr.ControllerSpec, a: pa.Analysis) -> list[tuple[str, str]]:
    """The controller's parameters with units, and its EM mode open vs closed loop (table rows)."""
    u_in, u_out = names.unit(ctrl.input), names.unit(ctrl.output)
    w_em = abs(a.em.imag)
    h = complex(ctrl.transfer(1j * w_em))
    d = ctrl.design
    rows = [("pair (actuator → measured)", names.pair(ctrl.input, ctrl.output)),
            ("structure", "H(s) = K · sTw/(1+sTw) · Π (1+sT1)/(1+sT2)"),
            ("gain K", f"{ctrl.K:.4g} {u_in}/{u_out}"),
            ("washout Tw", f"{ctrl.Tw:g} s")]
    for i, (t1, t2) in enumerate(ctrl.stage_list, 1):
        rows.append((f"stage {i}: T1 / T2", f"{t1:.3g} s / {t2:.3g} s ("
                     f"{'lead' if t1 > t2 else 'lag'})"))
    rows += [(f"H(jω) at the EM frequency ({w_em / (2 * math.pi):.3f} Hz)",
              f"{abs(h):.3g} {u_in}/{u_out} ∠ {math.degrees(cmath.phase(h)):+.1f}°"),
             ("output limits", f"{ctrl.u_min:+.3g} … {ctrl.u_max:+.3g} {u_in}"),
             ("sample period Ts (Tustin)", f"{ctrl.Ts * 1e3:g} ms"),
             ("anti-windup", f"back-calculation, Tt = {ctrl.Tt:g} s" if ctrl.anti_windup
              else "none (plain clip)"),
             ("design", f"{d.get('method', 'residue')}, target ζ = "
              f"{float(d.get('target_zeta', spec.zeta)):g}"),
             ("EM mode, open loop", _fmt(a.em)),
             ("EM mode, closed loop (design)", _fmt(complex(d["em_closed_loop"])))]
    return rows


def params_rows(params: om.SystemParams) -> list[tuple[str, float, str, str, bool]]:
    """(name, value, unit, meaning, changed from the default) of every SystemParams field."""
    return [(f.name, float(getattr(params, f.name)), *PARAM_INFO[f.name],
             getattr(params, f.name) != getattr(_DEFAULT, f.name))
            for f in dataclasses.fields(params)]


def _locus_text(loc: GainLocus) -> str:
    """One line: ζ of the EM mode at 0×, 1×, 2× and the smallest ζ of all modes at 1× and 2×."""
    parts = []
    for g in (0.0, 1.0, 2.0):
        if g <= loc.gains.max():
            parts.append(f"{float(om.damping_ratio(loc.at(g))):.3f} ({g:g}×)")
    zmin = om.damping_ratio(loc.eigenvalues).min(axis=1)
    i1 = int(np.argmin(np.abs(loc.gains - 1.0)))
    text = (f"Here ζ of the EM mode goes {' → '.join(parts)}; the least damped closed-loop "
            f"mode has ζ = {zmin[i1]:.3f} at 1× and {zmin[-1]:.3f} at {loc.gains[-1]:g}×.")
    if loc.switched.any():
        text += (f" The EM rule changes branch at {loc.gains[np.flatnonzero(loc.switched)[0]]:g}×"
                 " (the note in the figure says where it goes).")
    return text


def _controller_side(a: pa.Analysis, spec: pr.ControllerSpec, ctrl: Any, why: str, stale: bool
                     ) -> tuple[dict[str, Any], dict[str, str], GainLocus | None]:
    if ctrl is None:
        fig = fg.empty_figure(LOCUS_TITLE, why or "no controller")
        fig["layout"]["xaxis"] = {"visible": False, "title": {"text": "real part σ (1/s)"}}
        fig["layout"]["yaxis"] = {"visible": False, "title": {"text": "imaginary part ω (rad/s)"}}
        return ({"gain_locus": fig},
                {"controller": f"_{why}_", "closed_loop": "", "locus": ""}, None)
    loc = gain_locus(a.lin, ctrl, DEFAULT_GAINS, a.modes)
    i1 = int(np.argmin(np.abs(loc.gains - 1.0)))
    dom = names.dominant_labels(loc.states, loc.participation[i1])
    k_unit = f"{names.unit(ctrl.input)}/{names.unit(ctrl.output)}"
    fig = ft.gain_locus_figure(loc.gains, loc.em, loc.eigenvalues, loc.switched, K=ctrl.K,
                               k_unit=k_unit, least_stable=loc.least_stable_other(), stale=stale)
    md = {"controller": ft.key_value_table(spec.label(), controller_rows(ctrl, spec, a)),
          "closed_loop": ("**Closed-loop modes at the design gain** (least damped first)\n\n"
                          + ft.eigen_table(loc.eigenvalues[i1], dom, em_index=int(loc.em_index[i1]))),
          "locus": _locus_text(loc)}
    return {"gain_locus": fig}, md, loc


def teaching_updates(a: pa.Analysis, spec: pr.ControllerSpec, ctrl: Any = None, why: str = "",
                     *, stale: bool = False) -> TeachingUpdate:
    """The tab's figures and tables for analysis ``a`` and the chosen controller.

    Parameters
    ----------
    a : Analysis
    spec : ControllerSpec
        The chosen controller.
    ctrl : LeadLagController or PSSController, optional
        ``spec`` designed at ``a`` (:func:`designed_controller`); None: no loop.
    why : str
        Why there is no loop (shown instead of the locus) when ``ctrl`` is None.
    stale : bool
        Mark the figures stale.

    Returns
    -------
    TeachingUpdate
    """
    t0 = time.perf_counter()
    ms = mode_shape(a.modes)
    labels = [names.display(s) for s in ms.states]
    figs = {"mode_shape": ft.mode_shape_compass(labels, ms.shape, eigenvalue=ms.eigenvalue,
                                                 stale=stale),
            "participation": ft.participation_bars([names.describe(s) for s in ms.states],
                                                   ms.participation, stale=stale)}
    md = {"shape": ft.mode_shape_table(labels, [names.unit(s) for s in ms.states], ms.shape,
                                       ms.participation),
          "params": ft.params_table(params_rows(a.params))}
    f2, md2, loc = _controller_side(a, spec, ctrl, why, stale)
    figs.update(f2)
    md.update(md2)
    for key, spec_ in figs.items():      # what a test (or an export) reads back from the page
        spec_["layout"]["meta"] = {"id": key, "controller": spec.label(), "stale": stale,
                                   "inputs": a.inputs.describe()}
    return TeachingUpdate(figs, md, loc, time.perf_counter() - t0)


@dataclass
class TeachingView:
    """The tab's output handles (per browser)."""

    stale_md: viser.GuiMarkdownHandle
    shape_fig: viser.GuiPlotlyHandle
    shape_md: viser.GuiMarkdownHandle
    part_fig: viser.GuiPlotlyHandle
    ctrl_md: viser.GuiMarkdownHandle
    eig_md: viser.GuiMarkdownHandle
    locus_fig: viser.GuiPlotlyHandle
    locus_md: viser.GuiMarkdownHandle
    params_md: viser.GuiMarkdownHandle

    def show(self, up: TeachingUpdate) -> None:
        """Write an update into the handles (and clear the STALE line)."""
        self.shape_fig.figure = fg.PrebuiltFigure(up.figures["mode_shape"])  # type: ignore[assignment]
        self.part_fig.figure = fg.PrebuiltFigure(up.figures["participation"])  # type: ignore[assignment]
        self.locus_fig.figure = fg.PrebuiltFigure(up.figures["gain_locus"])  # type: ignore[assignment]
        self.shape_md.content = up.markdown["shape"]
        self.ctrl_md.content = up.markdown["controller"]
        self.eig_md.content = up.markdown["closed_loop"]
        self.locus_md.content = up.markdown["locus"]
        self.params_md.content = up.markdown["params"]
        self.set_stale(False)

    def set_stale(self, stale: bool) -> None:
        """Say above the tab that it shows the last valid result (the setting is infeasible)."""
        text = ("**STALE**: the current setting is infeasible; this tab shows the last valid "
                "result." if stale else "")
        if self.stale_md.content != text:
            self.stale_md.content = text

    def figures(self) -> dict[str, dict[str, Any]]:
        """The plotly specs shown now, by export name."""
        out = {}
        for name, h in (("mode_shape", self.shape_fig), ("participation", self.part_fig),
                        ("gain_locus", self.locus_fig)):
            if isinstance(h.figure, fg.PrebuiltFigure):
                out[name] = h.figure.spec
        return out


def _plotly(gui: viser.GuiApi, title: str, aspect: float) -> viser.GuiPlotlyHandle:
    return gui.add_plotly(fg.PrebuiltFigure(  # type: ignore[arg-type]
        fg.empty_figure(title, "computing…")), aspect=aspect)


def build_teaching_tab(gui: viser.GuiApi, panel: Any) -> TeachingView:
    """Add the *Mode & controller* tab to the view panel and return its handles."""
    with panel.add_tab(TAB_TITLE, viser.Icon.COMPASS):
        stale = gui.add_markdown("")
        with gui.add_folder("EM mode shape and participation"):
            gui.add_markdown(texts.TEACH_MODE_SHAPE)
            shape_fig = _plotly(gui, "EM mode shape", 0.62)
            shape_md = gui.add_markdown("")
            part_fig = _plotly(gui, "Participation of each state in the EM mode", 0.5)
        with gui.add_folder("Controller and root locus"):
            gui.add_markdown(texts.TEACH_LOCUS)
            ctrl_md = gui.add_markdown("")
            eig_md = gui.add_markdown("")
            locus_fig = _plotly(gui, LOCUS_TITLE, 0.9)
            locus_md = gui.add_markdown("")
        with gui.add_folder("Parameters"):
            gui.add_markdown(texts.TEACH_PARAMS)
            params_md = gui.add_markdown("")
    return TeachingView(stale, shape_fig, shape_md, part_fig, ctrl_md, eig_md, locus_fig, locus_md,
                        params_md)
