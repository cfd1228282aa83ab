"""Lead-lag damping controller: structure, discrete implementation with anti-windup, residue design.

Structure (continuous, input units per output unit)::

    H(s) = K * sTw / (1 + sTw) * prod_i (1 + sT1_i) / (1 + sT2_i),   u_min <= u <= u_max

with one to three stages (``stages``; the default is two identical stages
T1/T2). For the feedback ``u = H(s) y`` the EM eigenvalue moves, to first
order, by ``Δλ = R H(λ)`` with the residue ``R = (c v)(w b)``.
:func:`design_lead_lag` gives H the phase that points ``R H(λ)`` straight to the
left (180°), flipping the sign of K when that needs less than ±90° of
compensation, then searches K on the closed-loop eigenvalues of the linear
model so that the EM mode reaches the target damping ratio. When that misses
the target it hands over to the optimiser
(:func:`owpp_model.controllers.tuning.tune_lead_lag`), which may use lag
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

from ..linear import LinearModel
from ..modal import ModalAnalysis, modal_analysis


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
    A = np.array([[-1.0 / Tw]])
    B = np.array([[1.0 / Tw]])
    C = np.array([[-1.0]])
    D = np.array([[1.0]])
    for T1, T2 in stages:
        r = T1 / T2
        n = A.shape[0]
        A = np.block([[A, np.zeros((n, 1))], [C / T2, np.array([[-1.0 / T2]])]])
        B = np.vstack([B, D / T2])
        C = np.hstack([r * C, np.array([[1.0 - r]])])
        D = r * D
    return A, B, K * C, K * D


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

    def __post_init__(self) -> None:
        self.stages = tuple((float(a), float(b)) for a, b in self.stages)
        if self.u_min is None:
            self.u_min = -self.u_max
        self._check()
        Ac, Bc, Cc, Dc = self.continuous_ss()
        n = Ac.shape[0]
        a = 0.5 * self.Ts
        inv = np.linalg.inv(np.eye(n) - a * Ac)       # Tustin, done once
        self._Ad_l = (inv @ (np.eye(n) + a * Ac)).tolist()
        self._Bd_l = (inv @ Bc * self.Ts)[:, 0].tolist()
        self._Cd_l = (Cc @ inv)[0].tolist()
        self._Dd = float(Dc[0, 0] + (Cc @ inv @ Bc)[0, 0] * a)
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

    def reset(self) -> None:
        """Zero the controller's states."""
        self._z = [0.0] * len(self._Bd_l)
        self._raw = 0.0

    def step(self, y: float, omega: float = 0.0) -> float:
        """One sample: output deviation ``y`` in, commanded increment (within own limits) out."""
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
        return min(max(raw, self.u_min), self.u_max)

    def applied(self, u: float) -> None:
        """The increment that reached the actuator: back-calculation on the washout state."""
        e = self._raw - u
        if self.anti_windup and e != 0.0 and self.K != 0.0:
            self._z[0] += min(self.Ts / self.Tt, 1.0) * e / self.K


def closed_loop_A(lin: LinearModel, ctrl: LeadLagController) -> np.ndarray:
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
    i, j = lin.input_index(ctrl.input), lin.output_index(ctrl.output)
    A, b, c, d = lin.A, lin.B[:, [i]], lin.C[[j], :], lin.D[j, i]
    Ac, Bc, Cc, Dc = ctrl.continuous_ss()
    dc = Dc[0, 0]
    if abs(1 - dc * d) < 1e-12:
        raise ValueError("the loop has an algebraic singularity (1 - Dc D = 0)")
    g = 1.0 / (1 - dc * d)
    top = np.hstack([A + g * dc * (b @ c), g * (b @ Cc)])
    bot = np.hstack([(1 + d * g * dc) * (Bc @ c), Ac + d * g * (Bc @ Cc)])
    return np.vstack([top, bot])


def _em_of(A_cl: np.ndarray, n_plant: int, k_delta: int, k_omega: int) -> tuple[complex, np.ndarray]:
    lam, V = np.linalg.eig(A_cl)
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    P = P / P.sum(axis=0, keepdims=True)
    score = np.where(lam.imag >= -1e-12, P[k_delta] + P[k_omega], -np.inf)
    return complex(lam[int(np.argmax(score))]), lam


def _zeta(lam: complex) -> float:
    return -lam.real / abs(lam) if abs(lam) > 0 else 1.0


def design_lead_lag(lin: LinearModel, input: str = "M2", output: str = "delta", zeta: float = 0.15,
                    Tw: float = 10.0, u_max: float = 0.1, Ts: float = 0.01,
                    modes: ModalAnalysis | None = None) -> LeadLagController:
    """Design a lead-lag damping controller for one input-output pair.

    Parameters
    ----------
    lin : LinearModel
    input, output : str
        Actuator (a column of B) and measured signal (a row of C).
    zeta : float
        Target damping ratio of the EM mode, in (0, 1).
    Tw : float
        Washout time constant, s.
    u_max : float
        Output limit, input units.
    Ts : float
        Sample period of the discrete implementation, s.
    modes : ModalAnalysis, optional

    Returns
    -------
    LeadLagController
        ``design["achieved_zeta"]`` is the closed-loop EM damping of the linear
        model. A gain counts as reaching the target only if every closed-loop
        mode stays stable; when none does, the gain maximising the smallest
        damping (of the EM mode and all others) is used and
        ``design["reached"]`` is False.

    Raises
    ------
    ValueError
        Unknown names, a target outside (0, 1), or a pair whose residue at the
        EM mode is zero (the input cannot move the mode or the output cannot
        see it).
    """
    if not 0 < zeta < 1:
        raise ValueError(f"target damping ratio must lie in (0, 1), got {zeta}")
    i, j = lin.input_index(input), lin.output_index(output)
    modes = modes or modal_analysis(lin)
    lam = modes.em
    v, w = modes.right[:, modes.em_index], modes.left[modes.em_index, :]
    b, c = lin.B[:, i], lin.C[j, :]
    R = complex((c @ v) * (w @ b))
    scale = np.linalg.norm(b) * np.linalg.norm(c) * np.linalg.norm(v) * np.linalg.norm(w)
    if scale == 0 or abs(R) <= 1e-9 * scale:
        raise ValueError(
            f"{output} -> {input} cannot damp the EM mode: its residue is zero "
            f"(|R| = {abs(R):.2e}; the input does not move the mode or the output does not see it)")
    wash = lam * Tw / (1 + lam * Tw)
    phi = math.pi - cmath.phase(R) - cmath.phase(wash)
    phi = (phi + math.pi) % (2 * math.pi) - math.pi
    sign = 1.0
    if abs(phi) > math.pi / 2:
        sign = -1.0
        phi -= math.copysign(math.pi, phi)
    wc = abs(lam)
    phs = phi / 2
    T1 = T2 = 1.0 / wc
    for _ in range(30):  # refine so that the two stages give exactly phi at s = lambda
        s = math.sin(max(-1.4, min(1.4, phs)))
        alpha = (1 + s) / (1 - s)
        T2 = 1.0 / (wc * math.sqrt(alpha))
        T1 = alpha * T2
        got = 2 * cmath.phase((1 + lam * T1) / (1 + lam * T2))
        err = phi - got
        if abs(err) < 1e-10:
            break
        phs += err / 2
    n = lin.A.shape[0]
    kd, kw = lin.states.index("delta"), lin.states.index("omega")
    unit = LeadLagController(input, output, sign, Tw, T1, T2, u_max, Ts)
    H1 = unit.transfer(lam)
    # first-order estimate of the gain moving sigma to the target, then a search
    sigma_t = -zeta * abs(lam.imag) / math.sqrt(1 - zeta**2)
    K0 = max(abs(sigma_t - lam.real) / abs(R * H1), 1e-12)

    def evaluate(K: float) -> tuple[float, float, complex, np.ndarray]:
        """(EM damping, smallest damping of all closed-loop modes, EM eigenvalue, all)."""
        ctrl = LeadLagController(input, output, sign * K, Tw, T1, T2, u_max, Ts)
        em, ev = _em_of(closed_loop_A(lin, ctrl), n, kd, kw)
        return _zeta(em), min(_zeta(x) for x in ev), em, ev

    def good(K: float) -> bool:
        z_em, z_min, _, _ = evaluate(K)
        return z_em >= zeta and z_min > 0

    grid = K0 * np.logspace(-3, 3, 61)
    ok = [good(K) for K in grid]
    if any(ok):
        k = ok.index(True)
        lo, hi = (grid[k - 1], grid[k]) if k > 0 else (0.0, grid[0])
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if good(mid):
                hi = mid
            else:
                lo = mid
        K = hi
        reached = True
    else:  # best achievable: maximise the smallest damping of the EM mode and all others
        scores = [min(evaluate(K)[:2]) for K in grid]
        K = float(grid[int(np.argmax(scores))])
        reached = False
    z_ach, _, em_cl, ev = evaluate(K)
    return LeadLagController(
        input, output, sign * K, Tw, T1, T2, u_max, Ts,
        design={
            "mode": lam, "residue": R, "phase_compensation_deg": math.degrees(phi),
            "sign": sign, "target_zeta": zeta, "achieved_zeta": z_ach, "reached": reached,
            "em_closed_loop": em_cl, "closed_loop_eigenvalues": ev,
            "max_closed_loop_real": float(np.max(ev.real)),
        },
    )
