"""Lead-lag damping controller: structure, discrete implementation with anti-windup, residue design.

Structure (continuous, input units per output unit)::

    H(s) = K * sTw / (1 + sTw) * prod_i (1 + sT1_i) / (1 + sT2_i),   u_min <= u <= u_max

with one to three stages (``stages``; the default is two identical stages
T1/T2). For the feedback ``u = H(s) y`` the EM eigenvalue moves, to first
order, by ``Δλ = R H(λ)`` with the residue ``R = (c v)(w b)``.
:func:`residue_lead_lag` gives H the phase that points ``R H(λ)`` straight to
the left (180°), with the hold's half sample and the measurement delay counted
(:func:`loop_lag`), flipping the sign of K when that needs less than ±90° of
compensation, then searches K on the eigenvalues of the sampled, delayed loop
that runs (:mod:`owpp_model.controllers.sampled_loop`) so that the EM mode,
followed from the open loop's, reaches the target damping ratio.
:func:`owpp_model.controllers.lead_lag.design.design_lead_lag` starts from it and, when
it misses the target, hands over to the optimiser
(:func:`owpp_model.controllers.lead_lag.tuning.tune_lead_lag`), which may use lag
stages, another number of stages and another gain.

The controller runs in discrete time (Tustin) at Ts. Anti-windup
(back-calculation on the washout state, docs/control.md): after each sample
the simulator reports the increment that actually reached the actuator
(:meth:`LeadLagController.applied`); the part of the command that was not
delivered, ``e = u_cmd - u``, moves the washout state by ``(Ts/Tt) e / K``, so
the filter's slow memory follows what the actuator can do with time constant
``Tt`` instead of holding the command beyond the limit for ~Tw seconds.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field

import numpy as np

from ...analysis.eigen import damping_ratio, eigen, mode_measures
from ...analysis.modal import ModalAnalysis, modal_analysis
from ...model.linear import LinearModel
from ..margins import loop_margins
from ..sampled_loop import (
    default_delay,
    delay_samples,
    follow_branch,
    held_plant,
    s_plane,
    sampled_loop,
    sampled_loop_matrix,
    tustin,
    zoh,
)


class ControllerParameterError(ValueError):
    """A controller parameter outside its valid range."""


def series_ss(stages: tuple[tuple[float, float], ...], Tw: float, K: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space of ``K sTw/(1+sTw) prod (1+sT1)/(1+sT2)``: washout state first, then the stages.

    Returns
    -------
    Ac (n, n), Bc (n, 1), Cc (1, n), Dc (1, 1) ndarrays, n = 1 + len(stages)
    """
    # washout: z' = (y - z)/Tw, w = y - z; stage: z' = (in - z)/T2, out = r in + (1 - r) z
    n = 1 + len(stages)
    A, B, C = np.zeros((n, n)), np.zeros((n, 1)), np.zeros((1, n))
    A[0, 0], B[0, 0], C[0, 0] = -1.0 / Tw, 1.0 / Tw, -1.0
    D = 1.0
    for k, (T1, T2) in enumerate(stages, start=1):
        r = T1 / T2
        A[k, :k] = C[0, :k] / T2
        A[k, k] = -1.0 / T2
        B[k, 0] = D / T2
        C[0, :k] *= r
        C[0, k] = 1.0 - r
        D *= r
    return A, B, K * C, np.array([[K * D]])


@dataclass
class LeadLagController:
    """A lead-lag controller implementing the DampingController protocol (v2).

    Attributes
    ----------
    input, output : str
        Actuator and measured signal.
    K : float
        Gain, input unit per output unit (sign included).
    Tw, T1, T2 : float
        Washout and stage time constants, s (two identical stages T1/T2 unless
        ``stages`` is given).
    u_max : float
        Upper output limit (> 0), input units.
    Ts : float
        Sample period, s.
    design : dict
        How it was designed (mode, residue, target and achieved damping,
        closed-loop eigenvalues of the linear model, method).
    u_min : float, optional
        Lower output limit (< 0), input units; default ``-u_max``.
    stages : tuple of (T1, T2), optional
        One to three stages, s; overrides ``T1``/``T2`` when given.
    anti_windup : bool
        Back-calculation on the washout state (module docstring); False gives
        a naive clip.
    Tt : float
        Tracking time constant of the anti-windup, s.
    Td : float
        Measurement delay, s, a whole number of samples ``Ts`` (default 0; the design
        functions give :func:`~owpp_model.controllers.sampled_loop.default_delay`). The
        simulators hand the controller the measurement ``Td`` late
        (:class:`~owpp_model.simulation.result.Actuation`).
    """

    input: str
    output: str
    K: float
    Tw: float
    T1: float
    T2: float
    u_max: float = 0.1
    Ts: float = 0.01
    design: dict = field(default_factory=dict)
    u_min: float | None = None
    stages: tuple = ()
    anti_windup: bool = True
    Tt: float = 0.5
    Td: float = 0.0

    def __post_init__(self) -> None:
        self.stages = tuple((float(a), float(b)) for a, b in self.stages)
        if self.u_min is None:
            self.u_min = -self.u_max
        self._check()
        Ac, Bc, Cc, Dc = self.continuous_ss()
        Ad, Bd, Cd, self._Dd = tustin(Ac, Bc, Cc, Dc, self.Ts)    # done once
        self._Ad_l, self._Bd_l, self._Cd_l = Ad.tolist(), Bd.tolist(), Cd.tolist()
        self.n_delay = delay_samples(self.Td, self.Ts)
        self.reset()

    def _check(self) -> None:
        for name in ("Tw", "T1", "T2", "u_max", "Ts", "Tt"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ControllerParameterError(
                    f"{type(self).__name__}.{name} must be a finite number > 0, got {v}")
        if not (math.isfinite(self.u_min) and self.u_min < 0):
            raise ControllerParameterError(
                f"{type(self).__name__}.u_min must be a finite number < 0, got {self.u_min}")
        if not math.isfinite(self.K):
            raise ControllerParameterError(f"{type(self).__name__}.K must be finite, got {self.K}")
        if not 1 <= len(self.stage_list) <= 3:
            raise ControllerParameterError(f"a lead-lag has 1 to 3 stages, got {len(self.stage_list)}")
        if any(not (math.isfinite(t) and t > 0) for st in self.stage_list for t in st):
            raise ControllerParameterError(f"stage time constants must be > 0 s, got {self.stage_list}")

    @property
    def stage_list(self) -> tuple[tuple[float, float], ...]:
        """The stages (T1, T2) in use, s."""
        return self.stages if self.stages else ((self.T1, self.T2), (self.T1, self.T2))

    def transfer(self, s: complex) -> complex:
        """H(s) without limits."""
        h = self.K * s * self.Tw / (1 + s * self.Tw)
        for T1, T2 in self.stage_list:
            h *= (1 + s * T1) / (1 + s * T2)
        return h

    def continuous_ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """State space (Ac, Bc, Cc, Dc) of H(s): washout state, then one per stage."""
        return series_ss(self.stage_list, self.Tw, self.K)

    def discrete_ss(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The Tustin discretisation at ``Ts`` that :meth:`step` runs: ``(Ad (n, n), Bd (n,), Cd (n,), Dd)``.

        ``z' = Ad z + Bd y``, command ``Dd y + Cd z`` (``z`` before the update).
        """
        return np.array(self._Ad_l), np.array(self._Bd_l), np.array(self._Cd_l), self._Dd

    def reset(self) -> None:
        """Zero the controller's states."""
        self._z = [0.0] * len(self._Bd_l)
        self._raw = 0.0

    def step(self, y: float, omega: float = 0.0) -> float:
        """One sample: output deviation ``y`` in, the commanded increment out.

        The command is the filter's unlimited output: the simulator clips it to
        ``[u_min, u_max]`` and the actuator's headroom and reports what was
        applied (:meth:`applied`); a caller without a simulator clips it itself.
        """
        z = self._z
        if len(z) == 3:   # the default structure, unrolled (the simulator's inner loop)
            z1, z2, z3 = z
            (a11, a12, a13), (a21, a22, a23), (a31, a32, a33) = self._Ad_l
            b1, b2, b3 = self._Bd_l
            c1, c2, c3 = self._Cd_l
            raw = self._Dd * y + c1 * z1 + c2 * z2 + c3 * z3
            self._z = [a11 * z1 + a12 * z2 + a13 * z3 + b1 * y,
                       a21 * z1 + a22 * z2 + a23 * z3 + b2 * y,
                       a31 * z1 + a32 * z2 + a33 * z3 + b3 * y]
        else:
            raw = self._Dd * y + sum(c * zi for c, zi in zip(self._Cd_l, z, strict=True))
            self._z = [sum(a * zi for a, zi in zip(row, z, strict=True)) + b * y
                       for row, b in zip(self._Ad_l, self._Bd_l, strict=True)]
        self._raw = raw
        return raw

    def applied(self, u: float) -> None:
        """The increment that reached the actuator: back-calculation on the washout state."""
        e = self._raw - u
        if self.anti_windup and e != 0.0 and self.K != 0.0:
            self._z[0] += min(self.Ts / self.Tt, 1.0) * e / self.K


def loop_matrix(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, Ac: np.ndarray,
                Bc: np.ndarray, Cc: np.ndarray, Dc: np.ndarray) -> np.ndarray:
    """State matrix of plant (A, b, c, d) with controller (Ac, Bc, Cc, Dc) in positive feedback.

    ``u = H(s) y`` added to the plant input; ``b`` shape (n, 1), ``c`` shape (1, n).
    Raises ValueError for an algebraic loop with ``1 - Dc d = 0``.
    """
    dc = Dc[0, 0]
    if abs(1 - dc * d) < 1e-12:
        raise ControllerParameterError("the loop has an algebraic singularity (1 - Dc D = 0)")
    g = 1.0 / (1 - dc * d)
    n, m = A.shape[0], Ac.shape[0]
    out = np.empty((n + m, n + m))
    out[:n, :n] = A + g * dc * (b @ c)
    out[:n, n:] = g * (b @ Cc)
    out[n:, :n] = (1 + d * g * dc) * (Bc @ c)
    out[n:, n:] = Ac + d * g * (Bc @ Cc)
    return out


def pair_matrices(lin: LinearModel, input: str, output: str
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(A, b (n, 1), c (1, n), d) of one input-output pair of a linear model."""
    i, j = lin.input_index(input), lin.output_index(output)
    return lin.A, lin.B[:, [i]], lin.C[[j], :], float(lin.D[j, i])


def closed_loop_A(lin: LinearModel, ctrl) -> np.ndarray:
    """State matrix of the plant with the (continuous, unlimited) controller in the loop.

    Parameters
    ----------
    lin : LinearModel
    ctrl : object with ``input``, ``output`` and ``continuous_ss()``
        A lead-lag or a PSS.

    Returns
    -------
    ndarray, shape (n + n_c, n + n_c)
        Plant states first, then the controller's n_c states.
    """
    return loop_matrix(*pair_matrices(lin, ctrl.input, ctrl.output), *ctrl.continuous_ss())


class PairCannotActError(ValueError):
    """The input cannot move the EM mode, or the output cannot see it (zero residue)."""


class NonOscillatoryModeError(ValueError):
    """The EM mode is real (overdamped): there is no swing to damp and no frequency to
    design a phase compensation at."""


OSCILLATORY_MIN_IMAG = 1e-6
"""|Im λ| (rad/s) below which the EM mode counts as real, hence not oscillatory."""


def require_oscillatory(lam: complex) -> None:
    """Raise :class:`NonOscillatoryModeError` if the EM eigenvalue ``lam`` (1/s) is real."""
    if not abs(lam.imag) >= OSCILLATORY_MIN_IMAG:
        raise NonOscillatoryModeError(
            f"The EM mode is not oscillatory here (λ = {lam.real:.4g} 1/s, real; ζ = "
            f"{float(damping_ratio(lam)):.3g}): there is no swing for a damping controller to "
            "damp, so none is designed."
            + (" A large mechanical damping D overdamps the swing; a smaller D brings it back."
               if lam.real < 0 else ""))


def em_residue(lin: LinearModel, input: str, output: str, modes: ModalAnalysis | None = None
               ) -> tuple[complex, complex]:
    """(EM eigenvalue, residue R = (c v)(w b)) of a pair.

    Raises
    ------
    NonOscillatoryModeError
        If the EM mode is real (|Im λ| < :data:`OSCILLATORY_MIN_IMAG`), e.g. with a
        large mechanical damping D: a damping controller has nothing to damp, and
        the phase compensation, designed at the mode's frequency, is undefined.
    ValueError
        If the residue is zero (the pair cannot act on the mode).
    """
    i, j = lin.input_index(input), lin.output_index(output)
    modes = modes or modal_analysis(lin)
    lam = modes.em
    require_oscillatory(lam)
    v, w = modes.right[:, modes.em_index], modes.left[modes.em_index, :]
    b, c = lin.B[:, [i]], lin.C[[j], :]
    R = complex(mode_measures(lam, v, w, lin.A, b, c).residues[0, 0])
    scale = np.linalg.norm(b) * np.linalg.norm(c) * np.linalg.norm(v) * np.linalg.norm(w) / abs(w @ v)
    if scale == 0 or abs(R) <= 1e-9 * scale:
        raise PairCannotActError(
            f"{input} → {output} cannot damp the EM mode: its residue is zero "
            f"(|R| = {abs(R):.2e}; the input does not move the mode or the output does not see it)")
    return lam, R


def compensation(lam: complex, R: complex, Tw: float, n: int = 2) -> tuple[float, float, float, float]:
    """Residue phase compensation with ``n`` identical stages.

    Returns
    -------
    (sign, T1, T2, phi)
        Gain sign, stage time constants (s) and the compensated phase (rad)
        that turns ``R H(λ)`` to 180°.
    """
    wash = lam * Tw / (1 + lam * Tw)
    phi = math.pi - cmath.phase(R) - cmath.phase(wash)
    phi = (phi + math.pi) % (2 * math.pi) - math.pi
    sign = 1.0
    if abs(phi) > math.pi / 2:
        sign = -1.0
        phi -= math.copysign(math.pi, phi)
    wc = abs(lam)
    phs = phi / n
    T1 = T2 = 1.0 / wc
    for _ in range(30):  # refine so that the stages give exactly phi at s = lambda
        sn = math.sin(max(-1.4, min(1.4, phs)))
        alpha = (1 + sn) / (1 - sn)
        T2 = 1.0 / (wc * math.sqrt(alpha))
        T1 = alpha * T2
        err = phi - n * cmath.phase((1 + lam * T1) / (1 + lam * T2))
        if abs(err) < 1e-10:
            break
        phs += err / n
    return sign, T1, T2, phi


def _gain_search(lin: LinearModel, make, K0: float, zeta: float) -> tuple[float, bool]:
    """Smallest gain reaching EM damping ``zeta`` with every mode of the sampled loop stable,
    else the best (K, False).

    The gain enters the loop linearly (the Tustin realisation of ``K H`` is ``K`` times that of
    ``H``'s output matrices), so every loop on the gain grid is one stacked eigenvalue problem,
    and the EM mode is followed along the grid from the open loop (``K = 0``), then along each
    bisection step from the last gain where it is known.
    """
    c1 = make(1.0)
    plant = held_plant(lin, c1.input, c1.output, c1.Ts)
    Ad, Bd, Cd, Dd = c1.discrete_ss()
    nd = delay_samples(c1.Td, c1.Ts)
    Ts = c1.Ts

    def at(Ks: np.ndarray) -> np.ndarray:
        Ks = np.asarray(Ks, float)
        return sampled_loop_matrix(plant.Phi, plant.Gamma, plant.c, plant.d, Ad, Bd,
                                   Ks[:, None] * Cd, Ks * Dd, nd)

    def follow(mu: complex, Ka: float, Kb: float) -> complex:
        return follow_branch(lambda ks: at(Ka + ks * (Kb - Ka)), mu, steps=2)[0]

    def zeta_of(mu: complex) -> float:
        return float(damping_ratio(s_plane(mu, Ts)))

    grid = K0 * np.logspace(-3, 3, 61)
    z_min = damping_ratio(s_plane(np.linalg.eigvals(at(grid)), Ts)).min(axis=-1)
    mu, K_prev, em = complex(np.exp(plant.em0 * Ts)), 0.0, []
    for K in grid:
        mu = follow(mu, K_prev, K)
        em.append(mu)
        K_prev = K
    z_em = np.array([zeta_of(m) for m in em])
    ok = (z_em >= zeta) & (z_min > 0)
    if not ok.any():  # best achievable: maximise the smallest damping of the EM mode and all others
        return float(grid[int(np.argmax(np.minimum(z_em, z_min)))]), False
    k = int(np.argmax(ok))
    lo, hi = (grid[k - 1], grid[k]) if k > 0 else (0.0, grid[0])
    mu_lo = em[k - 1] if k > 0 else complex(np.exp(plant.em0 * Ts))
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        mu_mid = follow(mu_lo, lo, mid)
        zm = float(damping_ratio(s_plane(np.linalg.eigvals(at(np.array([mid]))[0]), Ts)).min())
        if zeta_of(mu_mid) >= zeta and zm > 0:
            hi = mid
        else:
            lo, mu_lo = mid, mu_mid
    return float(hi), True


def continuous_loop(lin: LinearModel, ctrl) -> tuple[complex, np.ndarray]:
    """(EM eigenvalue, all eigenvalues) of the continuous, undelayed loop, 1/s: the idealisation
    the sampled loop is compared with; the EM mode followed from the open loop's
    (:func:`~owpp_model.controllers.sampled_loop.follow_branch`)."""
    A, b, c, d = pair_matrices(lin, ctrl.input, ctrl.output)
    Ac, Bc, Cc, Dc = ctrl.continuous_ss()

    def at(kappas: np.ndarray) -> np.ndarray:
        return np.stack([loop_matrix(A, b, c, d, Ac, Bc, k * Cc, k * Dc) for k in kappas])

    lam0 = complex(modal_analysis(lin).em)
    em, _ = follow_branch(at, lam0, discrete=False)
    return em, np.linalg.eigvals(at(np.array([1.0]))[0])


def describe_loop(lin: LinearModel, ctrl) -> dict:
    """What a lead-lag or PSS does on the linear model: the modes of the sampled, delayed loop
    that runs (:func:`~owpp_model.controllers.sampled_loop.sampled_loop`), and beside them,
    labelled ``continuous_*``, those of the continuous idealisation.

    Returns
    -------
    dict
        ``em_closed_loop`` (complex, 1/s), ``closed_loop_eigenvalues`` (N,), ``achieved_zeta``
        (the EM mode's ζ), ``zeta_min`` (every mode's smallest), ``max_closed_loop_real`` (1/s),
        ``stable``, ``em_crossing``, ``Ts``, ``Td`` (s): the sampled loop's;
        ``continuous_em``, ``continuous_achieved_zeta``, ``continuous_zeta_min``: the
        continuous loop's; ``margins`` (:class:`~owpp_model.controllers.margins.LoopMargins`)
        and ``margins_missed`` (its sentences for the floors missed); ``loop = "sampled"``.
    """
    loop = sampled_loop(lin, ctrl)
    em_c, ev_c = continuous_loop(lin, ctrl)
    m = loop_margins(lin, ctrl)
    return {"loop": "sampled", "Ts": loop.Ts, "Td": loop.Td, "margins": m,
            "margins_missed": m.missed,
            "em_closed_loop": loop.em, "closed_loop_eigenvalues": loop.eigenvalues,
            "achieved_zeta": loop.zeta_em, "zeta_min": loop.zeta_min,
            "max_closed_loop_real": float(np.max(loop.eigenvalues.real)),
            "stable": loop.stable, "em_crossing": loop.em_crossing,
            "continuous_em": em_c, "continuous_achieved_zeta": float(damping_ratio(em_c)),
            "continuous_zeta_min": float(damping_ratio(ev_c).min())}


def loop_lag(lam: complex, Ts: float, Td: float) -> complex:
    """``exp(-λ (Td + Ts/2))``: to first order what the hold (half a sample) and the measurement
    delay do to the loop gain at the mode ``λ`` (1/s), dimensionless."""
    return cmath.exp(-lam * (Td + 0.5 * Ts))


def residue_lead_lag(lin: LinearModel, input: str = "M2", output: str = "delta", zeta: float = 0.15,
                     Tw: float = 10.0, u_max: float = 0.1, Ts: float = 0.01,
                     modes: ModalAnalysis | None = None, *, u_min: float | None = None,
                     Td: float | None = None) -> LeadLagController:
    """Lead-lag by residue phase compensation (two identical stages) and a gain search.

    The classical design; :func:`owpp_model.controllers.lead_lag.design.design_lead_lag`
    starts from it and hands over to the optimiser when it misses the target.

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
    Td : float, optional
        Measurement delay, s (default
        :func:`~owpp_model.controllers.sampled_loop.default_delay` of the pair).

    Returns
    -------
    LeadLagController
        ``design`` is :func:`describe_loop`'s record of the sampled, delayed loop
        (``achieved_zeta``: the EM mode's ζ, ``zeta_min``: the smallest of all modes)
        with ``method = "residue"``, ``rival_modes`` (:func:`rival_modes`) and ``reached``:
        the EM mode has ``zeta``, every mode of the sampled loop is stable and no rival
        mode is damped less than ``zeta``. The compensated phase includes the hold's
        half sample and the delay (:func:`loop_lag`).

    Raises
    ------
    ValueError
        Unknown names, a target outside (0, 1), or a pair whose residue at the
        EM mode is zero (the input cannot move the mode or the output cannot
        see it).
    """
    if not 0 < zeta < 1:
        raise ControllerParameterError(f"target damping ratio must lie in (0, 1), got {zeta}")
    lam, R = em_residue(lin, input, output, modes)
    Td = default_delay(input, output) if Td is None else float(Td)
    sign, T1, T2, phi = compensation(lam, R * loop_lag(lam, Ts, Td), Tw)
    u_min = -u_max if u_min is None else u_min

    def make(K: float) -> LeadLagController:
        return LeadLagController(input, output, sign * K, Tw, T1, T2, u_max, Ts, u_min=u_min, Td=Td)

    sigma_t = -zeta * abs(lam.imag) / math.sqrt(1 - zeta**2)
    K0 = max(abs(sigma_t - lam.real) / abs(R * make(1.0).transfer(lam)), 1e-12)
    K, reached = _gain_search(lin, make, K0, zeta)
    ctrl = make(K)
    loop = describe_loop(lin, ctrl)
    rivals = rival_modes(lin, ctrl, zeta, em=loop["em_closed_loop"])
    ctrl.design = {"mode": lam, "residue": R, "phase_compensation_deg": math.degrees(phi),
                   "sign": sign, "target_zeta": zeta, "reached": reached and not rivals,
                   "method": "residue", "rival_modes": rivals, **loop}
    return ctrl


RIVAL_SHARE = 0.5
"""A closed-loop mode whose δ + ω participation is at least this share of the followed EM
mode's is a rival: it swings the rotor as much, so a design is not done while it is weaker."""


def rival_modes(lin: LinearModel, ctrl, zeta: float, *, em: complex | None = None) -> list[complex]:
    """Oscillatory modes of the sampled loop, other than the followed EM mode, that swing the
    rotor nearly as much (δ + ω participation ≥ :data:`RIVAL_SHARE` of the EM mode's) and
    are damped less than ``zeta`` (1/s, upper half plane). ``em``: the followed EM mode when
    already known (:func:`describe_loop`'s ``em_closed_loop``)."""
    A, b, c, d = pair_matrices(lin, ctrl.input, ctrl.output)
    Phi, Gamma = zoh(A, b, ctrl.Ts)
    M = sampled_loop_matrix(Phi, Gamma, c, d, *ctrl.discrete_ss(), delay_samples(ctrl.Td, ctrl.Ts))
    m = eigen(M, strict=False)
    if m.defective:
        return []
    lam = s_plane(m.eigenvalues, ctrl.Ts)
    kd, kw = lin.states.index("delta"), lin.states.index("omega")
    share = m.participation[kd] + m.participation[kw]
    em = sampled_loop(lin, ctrl).em if em is None else em
    k_em = int(np.argmin(np.abs(lam - em)))
    out = []
    for k in np.flatnonzero((lam.imag > OSCILLATORY_MIN_IMAG) & (damping_ratio(lam) < zeta)):
        if k != k_em and share[k] >= RIVAL_SHARE * share[k_em]:
            out.append(complex(lam[k]))
    return out
