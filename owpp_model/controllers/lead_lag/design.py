"""The lead-lag design the library offers: residue compensation, then the optimiser when it misses.

:func:`design_lead_lag` sits above :mod:`.lead_lag` (structure and the
classical residue design) and :mod:`.tuning` (the optimiser), so neither of
those imports the other.
"""

from __future__ import annotations

from ...analysis.modal import ModalAnalysis
from ...model.linear import LinearModel
from .controller import LeadLagController, residue_lead_lag
from .tuning import tune_lead_lag

__all__ = ["design_lead_lag"]


def design_lead_lag(lin: LinearModel, input: str = "M2", output: str = "delta", zeta: float = 0.15,
                    Tw: float = 10.0, u_max: float = 0.1, Ts: float = 0.01,
                    modes: ModalAnalysis | None = None, *, u_min: float | None = None,
                    optimise: bool = True, gain_max: float | None = None,
                    Td: float | None = None) -> LeadLagController:
    """Design a lead-lag damping controller for one input-output pair.

    First by residue phase compensation (two identical stages) and a gain
    search (:func:`.lead_lag.residue_lead_lag`); when that misses the target
    and ``optimise`` is True, by the optimiser
    (:func:`owpp_model.controllers.lead_lag.tuning.tune_lead_lag`, one to three lead or
    lag stages, ``zeta_cap=zeta``: the target with the least gain) started from
    it, keeping whichever has the larger smallest damping.

    Parameters
    ----------
    lin : LinearModel
    input, output : str
        Actuator (a column of B) and measured signal (a row of C).
    zeta : float
        Target damping ratio, in (0, 1).
    Tw : float
        Washout time constant, s.
    u_max, u_min : float
        Output limits, input units (``u_min`` defaults to ``-u_max``).
    Ts : float
        Sample period of the discrete implementation, s.
    modes : ModalAnalysis, optional
    optimise : bool
        Hand over to the optimiser when the residue design misses the target.
    gain_max : float, optional
        The optimiser's bound on the peak gain |H(jω)| (default
        :func:`owpp_model.controllers.lead_lag.tuning.default_gain_max`).
    Td : float, optional
        Measurement delay, s (default the pair's
        :func:`~owpp_model.controllers.sampled_loop.default_delay`).

    Every damping ratio is that of the sampled, delayed loop that runs
    (:mod:`owpp_model.controllers.sampled_loop`); ``design["continuous_*"]`` gives the
    continuous idealisation beside it.

    Returns
    -------
    LeadLagController
        ``design["achieved_zeta"]`` is the closed-loop EM damping of the linear
        model, ``design["zeta_min"]`` the smallest of all modes,
        ``design["method"]`` ``"residue"`` or ``"optimised"``. The residue
        design counts as reaching the target when the EM mode has ``zeta`` and
        every mode is stable; the optimised one when every mode has ``zeta``.

    Raises
    ------
    ValueError
        Unknown names, a target outside (0, 1), or a pair whose residue at the
        EM mode is zero (the input cannot move the mode or the output cannot
        see it).
    """
    ctrl = residue_lead_lag(lin, input, output, zeta, Tw, u_max, Ts, modes, u_min=u_min, Td=Td)
    if ctrl.design["reached"] or not optimise:
        return ctrl
    tuned = tune_lead_lag([lin], input, output, zeta=zeta, Tw=Tw, u_min=ctrl.u_min, u_max=u_max, Ts=Ts,
                          gain_max=gain_max, start=ctrl, zeta_cap=zeta, Td=ctrl.Td)
    return tuned if tuned.design["zeta_min"] > ctrl.design["zeta_min"] else ctrl
