"""Every statement docs/model.md makes about what the parameters do to the EM mode, checked on the model."""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import owpp_model as om


def em_zeta(params: om.SystemParams, cond: om.OperatingConditions,
            options: om.ModelOptions | None = None) -> float:
    """Damping ratio of the EM mode at one operating point."""
    op = om.solve_operating_point(params, cond, options or om.ModelOptions())
    lam = om.modal_analysis(om.linearize(op)).em
    return -lam.real / abs(lam)


P0 = om.SystemParams()
POINTS = {"light": om.LIGHT, "heavy": om.HEAVY}


def test_em_mode_is_negatively_damped_over_the_feasible_grid() -> None:
    zs = []
    for Pw in np.linspace(0.0, 1.5, 16):
        for Qw in np.linspace(-0.5, 0.5, 5):
            for P in np.linspace(0.0, 1.5, 16):
                try:
                    zs.append(em_zeta(P0, dc.replace(om.LIGHT, Pw=Pw, Qw=Qw, P=P)))
                except om.InfeasibleOperatingPointError:
                    pass
    zs = np.array(zs)
    assert len(zs) > 500
    assert zs.max() <= 1e-9
    assert -0.18 < zs.min() < -0.16
    assert em_zeta(P0, om.LIGHT) == pytest.approx(-0.113, abs=5e-4)
    assert em_zeta(P0, om.HEAVY) == pytest.approx(-0.082, abs=5e-4)


@pytest.mark.parametrize(("name", "d_zero"), [("light", 7.2), ("heavy", 4.5)])
def test_damping_d_moves_the_mode_left(name: str, d_zero: float) -> None:
    cond = POINTS[name]
    zs = [em_zeta(dc.replace(P0, D=D), cond) for D in (0.0, 2.0, 5.0, 10.0)]
    assert np.all(np.diff(zs) > 0)
    D0 = brentq(lambda D: em_zeta(dc.replace(P0, D=D), cond), 0.0, 30.0)
    assert D0 == pytest.approx(d_zero, abs=0.05)


def test_lowering_ka_makes_the_mode_less_damped_until_it_is_very_small() -> None:
    for cond in POINTS.values():
        assert em_zeta(dc.replace(P0, KA=20.0), cond) < em_zeta(P0, cond)
        assert em_zeta(dc.replace(P0, KA=400.0), cond) > em_zeta(P0, cond)
    assert em_zeta(dc.replace(P0, KA=20.0), om.LIGHT) == pytest.approx(-0.161, abs=1e-3)
    assert em_zeta(dc.replace(P0, KA=400.0), om.LIGHT) == pytest.approx(-0.091, abs=1e-3)
    assert em_zeta(dc.replace(P0, KA=2.0), om.LIGHT) > 0
    for KA in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 80.0, 140.0, 200.0, 400.0):
        assert em_zeta(dc.replace(P0, KA=KA), om.HEAVY) < 0


def test_network_frame_em_mode_is_positively_damped_whatever_ka() -> None:
    opts = om.ModelOptions(converter_frame="network")
    for cond in POINTS.values():
        for KA in (1e-4, 1.0, 20.0, 50.0, 140.0, 400.0):
            assert em_zeta(dc.replace(P0, KA=KA), cond, opts) > 0


def test_cdc_acts_non_monotonically() -> None:
    base_adm = 1.0 / (2 * math.pi * P0.f0)
    z = {c: em_zeta(dc.replace(P0, Cdc=c), om.LIGHT) for c in (base_adm, 0.1, 0.3, 1.0, 10.0)}
    assert min(z, key=z.get) in (0.1, 0.3)
    assert z[base_adm] == pytest.approx(-0.076, abs=1e-3)
    assert z[10.0] == pytest.approx(-0.044, abs=1e-3)
    assert z[base_adm] > z[1.0] and z[10.0] > z[1.0]


def _ranking(params: om.SystemParams, cond: om.OperatingConditions) -> tuple[dict, dict]:
    op = om.solve_operating_point(params, cond)
    lin = om.linearize(op)
    modes = om.modal_analysis(lin)
    meas = om.pbh_measures(lin, modes.em, modes)
    return (dict(zip(meas.inputs, meas.controllability, strict=True)),
            dict(zip(meas.outputs, meas.observability, strict=True)))


def test_fast_dc_link_changes_the_ranking() -> None:
    fast = dc.replace(P0, Cdc=om.DC_LINK_PRESETS["base admittance"])
    c_slow, _ = _ranking(P0, om.LIGHT)
    c_fast, _ = _ranking(fast, om.LIGHT)
    assert c_slow["M2"] == pytest.approx(0.0094, abs=1e-4)
    assert c_fast["M2"] == pytest.approx(0.0004, abs=1e-4)
    assert sorted(c_fast, key=c_fast.get, reverse=True)[:3] == ["Pw", "Upss", "delta2"]
    for cond in POINTS.values():
        c, o = _ranking(fast, cond)
        assert set(sorted(c, key=c.get, reverse=True)[:3]) == {"Pw", "Upss", "delta2"}
        assert o["delta"] < o["Qhvdc"] and o["delta"] < o["Vdc"]
