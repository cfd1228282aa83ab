"""The dashboard's teaching texts state facts about the model: every number and claim checked on it.

The numbers are read out of the texts in ``owpp_dash/content/texts.py`` (not copied
here), so a text edited to say something else fails until the model agrees.
"""

from __future__ import annotations

import dataclasses as dc
import re

import numpy as np
import pytest
from scipy.optimize import brentq

import owpp_model as om
from owpp_dash.content import texts
from owpp_dash.pipeline import analysis as pa
from owpp_dash.pipeline import runs as pr

P0 = om.SystemParams()
POINTS = {"light": om.LIGHT, "heavy": om.HEAVY}


def em_zeta(params: om.SystemParams, cond: om.OperatingConditions,
            options: om.ModelOptions | None = None) -> float:
    """Damping ratio of the EM mode at one operating point."""
    op = om.solve_operating_point(params, cond, options or om.ModelOptions())
    lam = om.modal_analysis(om.linearize(op)).em
    return -lam.real / abs(lam)


def _plain(text: str) -> str:
    """One line, ASCII minus signs."""
    return " ".join(text.split()).replace("−", "-")


def _find(pattern: str, text: str) -> tuple[str, ...]:
    m = re.search(pattern, text)
    assert m is not None, f"the text no longer says {pattern!r}"
    return m.groups()


def _tol(number: str) -> float:
    """Half a unit of the last printed digit."""
    decimals = len(number.split(".")[1]) if "." in number else 0
    return 0.5 * 10.0 ** -decimals


WHY = _plain(texts.MODES_WHY)


def test_the_modes_paragraph_is_the_one_on_the_modes_tab() -> None:
    assert texts.MODES_WHY in texts.TEACH_MODES
    assert "watch the circle move left" not in texts.TEACH_MODES.replace("\n", " ")


def test_em_damping_at_the_table_1_points() -> None:
    light, heavy = _find(r"ζ = (-[\d.]+) \(light\) and (-[\d.]+) \(heavy\)", WHY)
    assert em_zeta(P0, om.LIGHT) == pytest.approx(float(light), abs=_tol(light))
    assert em_zeta(P0, om.HEAVY) == pytest.approx(float(heavy), abs=_tol(heavy))
    assert "D = 0" in WHY and P0.D == 0.0


def test_raising_d_moves_the_mode_left_to_zero_damping_at_the_stated_d() -> None:
    d_light, d_heavy = _find(r"ζ = 0 at D ≈ ([\d.]+) light, ([\d.]+) heavy", WHY)
    for name, stated in (("light", d_light), ("heavy", d_heavy)):
        cond = POINTS[name]
        zs = [em_zeta(dc.replace(P0, D=D), cond) for D in (0.0, 2.0, 5.0, 10.0)]
        assert np.all(np.diff(zs) > 0), name                   # "the circle moves left"
        d0 = brentq(lambda D, c=cond: em_zeta(dc.replace(P0, D=D), c), 0.0, 30.0)
        assert d0 == pytest.approx(float(stated), abs=_tol(stated)), name


def test_what_ka_does_at_the_light_point() -> None:
    ka_low, z_low = _find(r"KA = (\d+) gives ζ = (-[\d.]+) \(worse\)", WHY)
    (ka_tiny,) = _find(r"\(KA ≈ (\d+)\) is positively damped", WHY)
    ka_high, z_high = _find(r"raising KA to (\d+) helps a little \(ζ = (-[\d.]+)\)", WHY)
    z0 = em_zeta(P0, om.LIGHT)

    def z(ka: float) -> float:
        return em_zeta(dc.replace(P0, KA=ka), om.LIGHT)

    assert z(float(ka_low)) == pytest.approx(float(z_low), abs=_tol(z_low))
    assert z(float(ka_low)) < z0                               # lowering KA: worse
    assert z(float(ka_tiny)) > 0                               # only a very low gain
    for ka in (5.0, 10.0, 40.0, 80.0):
        assert z(ka) < 0, ka
    assert z(float(ka_high)) == pytest.approx(float(z_high), abs=_tol(z_high))
    assert z0 < z(float(ka_high)) < 0                           # "helps a little"


def test_network_frame_is_positively_damped_whatever_ka() -> None:
    assert "frame to *network*" in WHY and "positively damped whatever KA" in WHY
    opts = om.ModelOptions(converter_frame="network")
    for cond in POINTS.values():
        for ka in (1e-3, 2.0, 20.0, 140.0, 400.0, 2000.0):
            z = em_zeta(dc.replace(P0, KA=ka), cond, opts)
            assert 0 < z < 0.2, (cond, ka)                         # lightly, but positively


def test_selection_tab_inputs_that_cannot_reach_the_generator() -> None:
    text = _plain(texts.TEACH_SELECTION)
    assert "M1, δ1 or Qw" in text and "M1 and Qw come alive; δ1 stays at zero" in text
    for wind, alive in (("constant_power", ()), ("constant_impedance", ("M1", "Qw"))):
        a = pa.analyse(pa.DashInputs(wind_model=wind))
        assert isinstance(a, pa.Analysis)
        R = np.abs(a.measures.residues)
        for name in ("M1", "delta1", "Qw"):
            col = R[:, a.measures.inputs.index(name)]
            assert bool(col.max() > 1e-6 * R.max()) is (name in alive), (wind, name)


def test_without_a_controller_the_rotor_slips_a_pole() -> None:
    assert "slips a pole" in _plain(texts.TEACH_SIM)
    op = om.solve_operating_point(P0, om.LIGHT)
    res = om.simulate(op, om.scenarios.PRESETS["paper_nonlinear_heavy"]())
    assert res.status == "pole_slip"


def test_best_pair_text_states_the_ranking_rule() -> None:
    text = _plain(texts.TEACH_BEST_PAIR)
    assert "keep synchronism come first" in text and "ITAE of Δω" in text
    op = om.solve_operating_point(P0, om.HEAVY)
    bp = om.best_pair(op, om.scenarios.PRESETS["paper_nonlinear_heavy"](), n_design=4,
                      n_simulate=4)
    sim = [p for p in bp.ranking if p.stage == "simulated"]
    ok = [p for p in sim if p.status == "ok"]
    assert ok and sim[:len(ok)] == ok                      # the ones that keep synchronism first
    assert [p.cost for p in ok] == sorted(p.cost for p in ok)
    for p in ok:
        short = max(0.0, bp.target_zeta - min(p.zeta_design, p.zeta_neighbours)) / bp.target_zeta
        assert p.cost == pytest.approx(p.itae * (1 + p.time_at_limit_pct / 100) * (1 + short))


def test_neural_identifier_error_is_small_jumps_at_the_fault_and_falls_again() -> None:
    text = _plain(texts.TEACH_NEURAL)
    assert "jumps when a fault suddenly changes the plant, and falls again" in text
    h = om.HEAVY                                   # shipped pre-trained weights
    a = pa.analyse(pa.DashInputs(Pw=h.Pw, Qw=h.Qw, P=h.P, Vt=h.Vt))
    assert isinstance(a, pa.Analysis)
    ctrl = pr.make_controller(pr.ControllerSpec(kind="neural"), a)
    res = pr.run_simulation(a, pr.DisturbanceSpec(), ctrl)        # fault at 10 s
    assert res.status == "ok"
    t, hist = ctrl.history["t"], ctrl.history
    err = np.abs(hist["omega"] - hist["omega_hat"])

    def mean(t0: float, t1: float) -> float:
        k = (t >= t0) & (t < t1) & np.isfinite(err)
        return float(np.mean(err[k]))

    before, at, after = mean(5.0, 10.0), mean(10.0, 11.0), mean(15.0, 20.0)
    assert at > 100 * before and after < at / 10
