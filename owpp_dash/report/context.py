"""What every report section shares: the context (model, output directory, cache),
the section and result types, and the conditions the figures are drawn for."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from owpp_model.analysis.modal import ModalAnalysis, modal_analysis
from owpp_model.analysis.selection import PBHMeasures, pbh_measures
from owpp_model.model.equilibrium import solve_operating_point
from owpp_model.model.linear import LinearModel, linearize
from owpp_model.model.options import ModelOptions
from owpp_model.model.params import HEAVY, LIGHT, OperatingConditions, SystemParams

from . import html as page_html

__all__ = [
    "CONDITIONS",
    "ZERO_TOL",
    "ReportContext",
    "SectionResult",
    "Section",
    "opts_text",
    "fmt",
    "order",
    "check_sections",
    "DuplicateSectionError",
]

CONDITIONS: dict[str, OperatingConditions] = {"light": LIGHT, "heavy": HEAVY}
"""Table 1 operating conditions the figures are drawn for."""

ZERO_TOL = 1e-9
"""Measures below this are drawn as structural zeros. For an input with b_i = 0 the
paper's measure is σ_min(λI - A), which is round-off: about eps ||A|| ≈ 1e-12 here
(||A|| ≈ 1e4 from KA/TA); every genuine measure of this model is above 1e-6."""


@dataclass
class ReportContext:
    """Everything a section needs: where to write, what model, shared results.

    Attributes
    ----------
    out : Path
        Output directory (created by the runner). Sections write only here,
        through :meth:`write_page`.
    params : SystemParams
    options : ModelOptions
        The base model options of the report.
    quick : bool
        Fewer sweep points and studies (for tests and a fast look).
    n_sweep : int
        Points per sweep.
    plotlyjs : {"inline", "directory"}
        Embed plotly.js in every page, or write ``plotly.min.js`` once beside them.
    cache : dict
        Results shared between sections (e.g. a sweep drawn twice); use :meth:`cached`.
    log : callable
        ``log(message)`` for progress lines.
    """

    out: Path
    params: SystemParams = field(default_factory=SystemParams)
    options: ModelOptions = field(default_factory=ModelOptions)
    quick: bool = False
    n_sweep: int = 101
    plotlyjs: str = "inline"
    cache: dict[str, Any] = field(default_factory=dict)
    log: Callable[[str], None] = print

    def cached(self, key: str, make: Callable[[], Any]) -> Any:
        """``make()`` once per report, shared by every section asking for ``key``."""
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]

    def point(self, cond: OperatingConditions, options: ModelOptions | None = None
              ) -> tuple[LinearModel, ModalAnalysis, PBHMeasures]:
        """Linear model, modes and EM-mode measures at one operating point."""
        o = options or self.options

        def make() -> tuple[LinearModel, ModalAnalysis, PBHMeasures]:
            lin = linearize(solve_operating_point(self.params, cond, o))
            modes = modal_analysis(lin)
            return lin, modes, pbh_measures(lin, modes.em, modes)

        return self.cached(f"point:{cond!r}:{o!r}", make)

    def write_page(self, name: str, title: str, figures: Sequence[dict[str, Any]], intro: str = "",
                   tables: Sequence[str] = ()) -> str:
        """Write ``name.html`` under :attr:`out` with the figure specs and HTML tables.

        Returns the file name (relative to :attr:`out`).
        """
        return page_html.write_page(self.out, name, title, figures, intro=intro, tables=tables,
                                    plotlyjs=self.plotlyjs)


@dataclass
class SectionResult:
    """What a section produced.

    Attributes
    ----------
    files : list of str
        Pages written (relative to the output directory).
    summary : dict
        JSON-serialisable numbers, stored under the section's key in summary.json.
    caption : str
        One or two sentences for index.html (HTML allowed).
    """

    files: list[str]
    summary: dict[str, Any]
    caption: str = ""


@dataclass(frozen=True)
class Section:
    """A report section: a key (``--only``), a title and ``func(ctx) -> SectionResult``.

    ``open_loop_only``: the section reproduces a study of the paper's open-loop inverter
    inputs (M2, δ2); with the vector-controlled inverter (``--frame vector``), where they are
    not inputs, it is skipped and the summary says why.
    """

    key: str
    title: str
    func: Callable[[ReportContext], SectionResult]
    open_loop_only: bool = False


class DuplicateSectionError(ValueError):
    """Two sections of one report share a key."""


def check_sections(sections: Sequence[Section]) -> None:
    """Raise :class:`DuplicateSectionError` if two sections share a key."""
    seen: set[str] = set()
    for s in sections:
        if s.key in seen:
            raise DuplicateSectionError(f"report section {s.key!r} is already registered; "
                                        "every section needs its own key")
        seen.add(s.key)


def opts_text(o: ModelOptions) -> str:
    """The model options in words (for figure subtitles and the index)."""
    return (f"converter angles in the {o.converter_frame} frame, {o.wind_model.replace('_', '-')} "
            f"wind farm, inverter holds {o.inverter_target.replace('_', ' ')}")


def fmt(v: float) -> str:
    """A measure for a caption: "0" for a structural zero, else three digits."""
    return "0" if abs(v) < ZERO_TOL else f"{v:.3g}"


def order(names: Sequence[str], values: Sequence[float]) -> list[str]:
    """Names sorted by descending value, structural zeros left out."""
    v = np.asarray(values, float)
    return [names[i] for i in np.argsort(-v, kind="stable") if v[i] >= ZERO_TOL]

