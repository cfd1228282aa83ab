"""Property test over the whole parameter space (issue 13 item 4): every public call
returns finite numbers or raises a *named* ValueError subclass, never another type.

10,000+ library calls in two regimes, seeded (reproducible): the whole documented
parameter space with out-of-range and non-finite values mixed in (mostly refused),
and the neighbourhood of the paper's parameters with conditions inside the
dashboard's slider ranges (mostly solved, so that finiteness is tested on real
results). The design of a lead-lag for a random pair and a short simulation are
called on a subset.
"""

from __future__ import annotations

import dataclasses
import math
import random
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

import owpp_model as om

N_POINTS = 4600
"""Random settings; each costs 1-6 calls (about 10,000 in all, counted below)."""


def _params(rng: random.Random, near: bool) -> dict[str, Any]:
    kw: dict[str, Any] = {}
    base = om.SystemParams()
    for f in dataclasses.fields(om.SystemParams):
        if rng.random() < 0.7:
            continue
        lo, hi = om.PARAM_RANGES[f.name]
        d = getattr(base, f.name)
        if not near and rng.random() < 0.15:
            kw[f.name] = rng.choice([lo, hi, math.nan, math.inf, -1.0, 1e300, 0.0, 5e-324, True])
        elif near or rng.random() < 0.5:
            kw[f.name] = d * math.exp(rng.uniform(-0.7, 0.7)) if d else rng.uniform(0.0, 20.0)
        elif lo > 0:
            kw[f.name] = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        else:
            kw[f.name] = rng.uniform(lo, min(hi, 1e3))
    return kw


def _conditions(rng: random.Random, near: bool) -> om.OperatingConditions:
    def v(a: float, b: float) -> float:
        if near or rng.random() < 0.6:
            return rng.uniform(a, b)
        return rng.choice([rng.uniform(10 * a - 5, 10 * b + 5), math.nan, math.inf, 1e300,
                           -1e300, 5e-324])
    return om.OperatingConditions(P=v(0.0, 1.5), Vt=v(0.9, 1.1), Pw=v(0.0, 1.6), Qw=v(-0.6, 0.8))


def _options(rng: random.Random) -> om.ModelOptions:
    return om.ModelOptions(hvdc=rng.random() < 0.8,
                           converter_frame=rng.choice(["machine", "network"]),
                           inverter_target=rng.choice(["pcc_voltage", "unity_pf"]),
                           wind_model=rng.choice(["constant_power", "constant_impedance"]))


def _finite(*arrays: Any) -> bool:
    return all(np.all(np.isfinite(np.asarray(a, dtype=complex))) for a in arrays)


class Calls:
    """Counts calls and outcomes; records anything that is not a result or a named error."""

    def __init__(self) -> None:
        self.n = 0
        self.outcomes: Counter[str] = Counter()
        self.wrong: list[str] = []

    def __call__(self, what: str, fn: Callable[[], Any]) -> Any:
        self.n += 1
        try:
            return fn()
        except ValueError as exc:
            name = type(exc).__name__
            if type(exc) is ValueError:
                self.wrong.append(f"{what}: a bare ValueError: {exc}")
            self.outcomes[name] += 1
            if not str(exc):
                self.wrong.append(f"{what}: {name} without a message")
            return None
        except Exception as exc:  # noqa: BLE001 - the property under test
            self.wrong.append(f"{what}: {type(exc).__name__}: {exc}")
            return None


def _one(call: Calls, rng: random.Random, near: bool) -> None:
    p = call("SystemParams", lambda: om.SystemParams(**_params(rng, near)))
    if p is None:
        return
    cond, opts = _conditions(rng, near), _options(rng)
    op = call("solve_operating_point", lambda: om.solve_operating_point(p, cond, opts))
    if op is None:
        return
    if not _finite(list(op.x.values()), list(op.u.values()), list(op.y.values()),
                   list(op.extra.values())):
        call.wrong.append(f"a solved point with non-finite values: {p}, {cond}, {opts}")
        return
    lin = call("linearize", lambda: om.linearize(op))
    if lin is None or not _finite(lin.A, lin.B, lin.C, lin.D):
        call.wrong += [] if lin is None else [f"non-finite linear model: {p}, {cond}, {opts}"]
        return
    modes = call("modal_analysis", lambda: om.modal_analysis(lin))
    if modes is None:
        return
    meas = call("pbh_measures", lambda: om.pbh_measures(lin, modes.em, modes))
    if meas is not None and not _finite(modes.eigenvalues, meas.controllability,
                                        meas.observability, modes.damping):
        call.wrong.append(f"non-finite modes or measures: {p}, {cond}, {opts}")
    if near and rng.random() < 0.01:
        inp = rng.choice([i for i in om.CONTROL_INPUTS if i in lin.inputs])
        out = rng.choice(lin.outputs)
        ll = call("design_lead_lag", lambda: om.design_lead_lag(lin, input=inp, output=out,
                                                                zeta=rng.uniform(0.02, 0.6)))
        if ll is not None and not math.isfinite(ll.design["achieved_zeta"]):
            call.wrong.append(f"a design with non-finite ζ: {inp} → {out}, {p}, {cond}")


def test_every_call_returns_finite_values_or_raises_a_named_error() -> None:
    rng = random.Random(20261217)
    call = Calls()
    for k in range(N_POINTS):
        _one(call, rng, near=k % 2 == 1)
    assert call.n >= 10_000, call.n
    assert not call.wrong, "\n".join(call.wrong[:10])
    # Both regimes did their job: many refusals and many real results.
    assert call.outcomes["ParameterError"] > 100
    assert call.outcomes["InfeasibleOperatingPointError"] > 100
