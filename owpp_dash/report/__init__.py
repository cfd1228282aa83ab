"""``owpp-report``: the paper's results as self-contained HTML pages and ``summary.json``.

Presentation of :mod:`owpp_model` results, drawn with the dashboard's figure
builders (:mod:`owpp_dash.figures`), so a figure looks and is computed the same
in both. Layout:

- :mod:`.context`: :class:`ReportContext` (model, output directory, shared
  cache), :class:`Section`, :class:`SectionResult`, the conditions;
- :mod:`.html`: pages and files (everything is written under ``--out``);
- :mod:`.measures`, :mod:`.pairs`, :mod:`.sweeps`, :mod:`.time_domain`: the sections;
- :mod:`.sections`: :data:`SECTIONS`, the one explicit registry;
- :mod:`.runner`: :func:`run_report`; :mod:`.cli`: :func:`main` (``owpp-report``).
"""

from __future__ import annotations

from .cli import main
from .context import CONDITIONS, ZERO_TOL, DuplicateSectionError, ReportContext, Section, SectionResult
from .measures import OPTION_VARIANTS
from .pairs import CDC_VALUES
from .runner import UnknownSectionError, run_report
from .sections import SECTIONS
from .sweeps import P_SWEEP_MAX, P_SWEEP_WIND
from .time_domain import CONTROLLERS, STUDIES, ControllerChoice, Study

__all__ = [
    "main",
    "run_report",
    "ReportContext",
    "Section",
    "SectionResult",
    "SECTIONS",
    "CONDITIONS",
    "OPTION_VARIANTS",
    "P_SWEEP_WIND",
    "P_SWEEP_MAX",
    "CDC_VALUES",
    "ZERO_TOL",
    "CONTROLLERS",
    "ControllerChoice",
    "STUDIES",
    "Study",
    "DuplicateSectionError",
    "UnknownSectionError",
]
