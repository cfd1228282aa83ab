"""The report's sections, in order: the one registry (no registration by import).

To add a section, write ``f(ctx: ReportContext) -> SectionResult`` in a module
of this package and add ``Section(key, title, f)`` to :data:`SECTIONS`; a
caller may also pass its own sequence to :func:`owpp_dash.report.runner.run_report`
or :func:`owpp_dash.report.cli.main`.
"""

from __future__ import annotations

from .atlas import section_atlas
from .claim3 import section_claim3
from .context import Section, check_sections
from .measures import section_fig9, section_fig10, section_options
from .pairs import section_dc_link, section_ranking, section_scaling
from .sweeps import section_root_locus, section_sweep_p, section_sweep_pw
from .time_domain import section_time_domain

__all__ = ["SECTIONS"]

SECTIONS: tuple[Section, ...] = (
    Section("fig9", "Fig. 9: controllability per input (light and heavy)", section_fig9),
    Section("fig10", "Fig. 10: observability per output (light and heavy)", section_fig10,
            open_loop_only=True),
    Section("options", "Model options: converter frame and wind-farm model", section_options),
    Section("sweep_pw", "Fig. 3 sweep over the wind farm's power", section_sweep_pw),
    Section("sweep_p", "Sweep over the SG loading", section_sweep_p),
    Section("root_locus", "EM-mode root locus over Pw and over the SG loading", section_root_locus),
    Section("ranking", "Input-output pairs ranked three ways", section_ranking),
    Section("dc_link", "Sensitivity to the DC-link capacitance", section_dc_link),
    Section("scaling", "How units and state coordinates change each measure", section_scaling,
            open_loop_only=True),
    Section("time_domain", "Time responses: none vs PSS vs lead-lag vs neural (paper Section 5)",
            section_time_domain, open_loop_only=True),
    Section("claim3", "Claim 3 redone: controllers compared with real limits, off design, "
            "with and without the modulation limit", section_claim3),
    Section("atlas", "Claim 3 over the operating range: the robustness atlas at both Table 1 points",
            section_atlas),
)
"""Every section of ``owpp-report``, in the order they run and appear in the index."""

check_sections(SECTIONS)
