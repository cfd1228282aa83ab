"""A conventional power system stabiliser (PSS) on the exciter's supplementary input Upss.

Structure (Kundur 1994, sec. 12.5; IEEE Std 421.5 PSS1A without torsional filter)::

    Upss = K * sTw/(1+sTw) * prod_i (1+sT1_i)/(1+sT2_i) * y,   UPSS_MIN <= Upss <= UPSS_MAX

with ``y`` the speed deviation Δω (pu) or the electrical power deviation ΔPe
(pu; with the mechanical power constant, -ΔPe is the accelerating power, the
sign is in K). The output limits are the exciter-side ones of
:mod:`owpp_model.model.actuators` (Kundur: +0.1 ... +0.2 pu, -0.05 ... -0.1 pu; here
+0.1 / -0.05). It is a lead-lag on Upss: the same discrete implementation and
anti-windup (:class:`~owpp_model.controllers.lead_lag.controller.LeadLagController`),
designed by the same routine (:func:`design_lead_lag`, residue compensation,
then :func:`~owpp_model.controllers.lead_lag.tuning.tune_lead_lag` when that misses).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..model.actuators import UPSS_MAX, UPSS_MIN
from ..model.linear import LinearModel
from .lead_lag.controller import ControllerParameterError, LeadLagController
from .lead_lag.design import design_lead_lag

PSS_SIGNALS = ("omega", "Pe")
"""Measured signals a conventional PSS uses."""


@dataclass
class PSSController(LeadLagController):
    """A lead-lag acting on ``Upss`` from Δω or ΔPe (protocol v2); see the module docstring."""

    def __post_init__(self) -> None:
        if self.input != "Upss":
            raise ControllerParameterError(f"a PSS acts on Upss, not on {self.input!r}")
        if self.output not in PSS_SIGNALS:
            raise ControllerParameterError(
                f"a conventional PSS measures one of {PSS_SIGNALS}, not {self.output!r}")
        super().__post_init__()


def design_pss(lin: LinearModel, signal: str = "omega", zeta: float = 0.15, *, Tw: float = 10.0,
               u_min: float = UPSS_MIN, u_max: float = UPSS_MAX, Ts: float = 0.01,
               gain_max: float | None = None) -> PSSController:
    """Design a conventional PSS by the lead-lag routine.

    Parameters
    ----------
    lin : LinearModel
    signal : {"omega", "Pe"}
        The stabilising signal.
    zeta : float
        Target damping ratio, in (0, 1).
    Tw : float
        Washout, s.
    u_min, u_max : float
        Output limits, pu (default the exciter-side limits of :mod:`owpp_model.model.actuators`).
    Ts : float
        Sample period, s.
    gain_max : float, optional
        The optimiser's peak-gain bound.

    Returns
    -------
    PSSController
        With the design record of :func:`design_lead_lag` (``design["kind"] = "PSS"``).
    """
    if signal not in PSS_SIGNALS:
        raise ControllerParameterError(f"a conventional PSS measures one of {PSS_SIGNALS}, "
                                       f"not {signal!r}")
    ll = design_lead_lag(lin, "Upss", signal, zeta, Tw, u_max, Ts, u_min=u_min, gain_max=gain_max)
    pss = PSSController("Upss", signal, ll.K, ll.Tw, ll.T1, ll.T2, ll.u_max, ll.Ts,
                        u_min=ll.u_min, stages=ll.stages, Td=ll.Td)
    pss.design = {**ll.design, "kind": "PSS"}
    return pss


__all__ = ["PSSController", "PSS_SIGNALS", "design_pss"]
