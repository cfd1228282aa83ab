"""Physics core: operating point, linearisation, modes (issue 2).

These tests check the model against things that cannot be tuned: steady-state
power balance, the closed-form Heffron-Phillips constants of the textbook SMIB,
finite differences, and the nonlinear equations themselves.
"""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

import owpp_model as om
from owpp_model.model.dynamics import derivatives, network, outputs
from owpp_model.model.linear import jacobians
from owpp_model.model.variables import I_DELTA, I_EFD, I_EQ, I_M1, I_M2, I_OMEGA, I_VDC, I_VREF

P0 = om.SystemParams()
OPTION_SETS = [
    om.ModelOptions(),
    om.ModelOptions(converter_frame="network"),
    om.ModelOptions(inverter_target="unity_pf"),
    om.ModelOptions(wind_model="constant_impedance"),
    om.ModelOptions(hvdc=False),
]
CONDS = [om.LIGHT, om.HEAVY, om.OperatingConditions(P=0.2, Vt=1.02, Pw=0.5, Qw=-0.1)]


def unity_cond(c: om.OperatingConditions) -> om.OperatingConditions:
    """unity_pf sags |Vm|, which shrinks the line limit: use a lighter total flow."""
    return dataclasses.replace(c, Pw=min(c.Pw, 0.6))


@pytest.mark.parametrize("opts", OPTION_SETS, ids=lambda o: repr(o)[13:60])
@pytest.mark.parametrize("cond", CONDS, ids=["light", "heavy", "mixed"])
def test_operating_point_is_a_steady_state_with_power_balance(opts, cond):
    if opts.inverter_target == "unity_pf":
        cond = unity_cond(cond)
    op = om.solve_operating_point(P0, cond, opts)
    assert op.residual() <= 1e-10
    y = op.y
    assert y["Pe"] == pytest.approx(op.u["Pm"], abs=1e-12)       # Pm = Pe
    assert y["Pe"] == pytest.approx(cond.P, abs=1e-12)
    assert y["Vt"] == pytest.approx(cond.Vt, abs=1e-12)
    assert op.u["Vref"] == cond.Vt and op.u["Efd_ref"] == op.x["Efd"]   # the exciter's setpoints
    if opts.hvdc:
        n = network(op.x["delta"], op.x["Eq_prime"], op.x["Vdc"], op.u["M1"], op.u["M2"],
                    op.u["delta2"], cond.Pw, cond.Qw, P0, opts)
        assert n["Phvdc"] == pytest.approx(cond.Pw, abs=1e-10)   # Pw = HVDC power
        assert n["Pdc_in"] == pytest.approx(cond.Pw, abs=1e-10)
        assert y["V1"] == pytest.approx(opts.V1_ref, abs=1e-10)
        # the line carries what the SG and the inverter inject (lossless network)
        assert n["Pline"] == pytest.approx(cond.P + cond.Pw, abs=1e-10)
        if opts.inverter_target == "pcc_voltage":
            assert y["Vm"] == pytest.approx(opts.Vm_ref, abs=1e-12)
        else:
            assert y["Qhvdc"] == pytest.approx(0.0, abs=1e-10)
        assert 0 < op.u["M1"] <= P0.M_max and 0 < op.u["M2"] <= P0.M_max


def test_warm_start_reaches_the_same_unity_pf_point():
    opts = om.ModelOptions(inverter_target="unity_pf")
    c1 = om.OperatingConditions(P=0.3, Pw=0.5, Qw=0.0)
    c2 = dataclasses.replace(c1, Pw=0.52)
    cold = om.solve_operating_point(P0, c2, opts)
    warm = om.solve_operating_point(P0, c2, opts, warm_start=om.solve_operating_point(P0, c1, opts))
    assert warm.y["Vm"] == pytest.approx(cold.y["Vm"], abs=1e-12)
    assert warm.x["delta"] == pytest.approx(cold.x["delta"], abs=1e-12)


@pytest.mark.parametrize(
    "cond, needle",
    [
        (om.OperatingConditions(P=0.8, Pw=1.2), "line X3"),
        (om.OperatingConditions(P=0.6, Pw=0.9), "modulation index M2"),
        (om.OperatingConditions(P=0.2, Pw=0.5, Qw=-2.0), "modulation index M1"),
        (om.OperatingConditions(P=float("nan")), "finite"),
        (om.OperatingConditions(Pw=-0.1), "Pw"),
        (om.OperatingConditions(Vt=0.2), "Vt"),
    ],
)
def test_infeasible_conditions_raise_with_the_cause(cond, needle):
    with pytest.raises(om.InfeasibleOperatingPointError, match=needle):
        om.solve_operating_point(P0, cond)


def test_infeasible_smib_beyond_static_limit():
    opts = om.ModelOptions(hvdc=False)
    limit = 1.0 * P0.VB / (P0.Xt + P0.X3)
    om.solve_operating_point(P0, om.OperatingConditions(P=0.95 * limit), opts)
    with pytest.raises(om.InfeasibleOperatingPointError, match="static limit"):
        om.solve_operating_point(P0, om.OperatingConditions(P=1.01 * limit), opts)


@settings(max_examples=150, deadline=None)
@given(P=st.floats(-0.5, 2.5), Vt=st.floats(0.4, 1.6), Pw=st.floats(-0.5, 2.5),
       Qw=st.floats(-1.5, 1.5), opt=st.sampled_from(OPTION_SETS))
def test_random_conditions_either_raise_or_give_a_valid_point(P, Vt, Pw, Qw, opt):
    cond = om.OperatingConditions(P=P, Vt=Vt, Pw=Pw, Qw=Qw)
    try:
        op = om.solve_operating_point(P0, cond, opt)
    except om.InfeasibleOperatingPointError as e:
        assert str(e)
        return
    assert op.residual() <= 1e-10
    assert op.y["Vt"] == pytest.approx(Vt, abs=1e-10)
    if opt.hvdc:
        assert 0 < op.u["M1"] <= P0.M_max and 0 < op.u["M2"] <= P0.M_max


def _fd_jacobians(op, opts, h=1e-6):
    """Central finite differences of the nonlinear equations, independent of the complex step."""
    z0 = np.concatenate([op.x0, op.u0])
    nx = len(om.STATES)

    def fz(z):
        x, u = tuple(z[:nx]), tuple(z[nx:])
        f = derivatives(x, u, P0, opts)
        y = outputs(x, u, P0, opts)
        return np.array(f), np.array([y.get(k, 0.0) for k in om.OUTPUTS])

    cols_f, cols_y = [], []
    for k in range(z0.size):
        e = np.zeros_like(z0)
        e[k] = h
        fp, yp = fz(z0 + e)
        fm, ym = fz(z0 - e)
        cols_f.append((fp - fm) / (2 * h))
        cols_y.append((yp - ym) / (2 * h))
    J, Y = np.array(cols_f).T, np.array(cols_y).T
    return J[:, :nx], J[:, nx:], Y[:, :nx], Y[:, nx:]


@pytest.mark.parametrize("opts", OPTION_SETS, ids=lambda o: repr(o)[13:60])
def test_jacobians_match_finite_differences(opts):
    cond = unity_cond(om.LIGHT) if opts.inverter_target == "unity_pf" else om.LIGHT
    op = om.solve_operating_point(P0, cond, opts)
    for exact, fd in zip(jacobians(op), _fd_jacobians(op, opts), strict=True):
        scale = np.maximum(np.abs(exact), 1.0)
        assert np.max(np.abs(exact - fd) / scale) < 1e-6


def test_statespace_carries_names():
    op = om.solve_operating_point(P0, om.LIGHT)
    lin = om.linearize(op)
    ss = lin.to_statespace()
    assert list(ss.state_labels) == list(om.STATES)
    assert list(ss.input_labels) == list(om.INPUTS)
    assert list(ss.output_labels) == list(om.OUTPUTS)
    np.testing.assert_array_equal(ss.A, lin.A)


def heffron_phillips(p: om.SystemParams, op: om.OperatingPoint) -> dict[str, float]:
    """Closed-form De Mello-Concordia constants K1..K6 (ra = 0, external reactance Xe)."""
    Xe, V = p.Xt + p.X3, p.VB
    d0, Eq0 = op.x["delta"], op.x["Eq_prime"]
    Iq0 = V * math.sin(d0) / (p.Xq + Xe)
    Id0 = (Eq0 - V * math.cos(d0)) / (p.Xd_prime + Xe)
    Vtd0, Vtq0 = p.Xq * Iq0, Eq0 - p.Xd_prime * Id0
    Vt0 = math.hypot(Vtd0, Vtq0)
    EQ0 = Eq0 + (p.Xq - p.Xd_prime) * Id0
    return {
        "K1": (p.Xq - p.Xd_prime) * Iq0 * V * math.sin(d0) / (Xe + p.Xd_prime)
        + EQ0 * V * math.cos(d0) / (Xe + p.Xq),
        "K2": V * math.sin(d0) / (Xe + p.Xd_prime),
        "K3": (p.Xd_prime + Xe) / (p.Xd + Xe),
        "K4": V * (p.Xd - p.Xd_prime) * math.sin(d0) / (p.Xd_prime + Xe),
        "K5": p.Xq * Vtd0 / Vt0 * V * math.cos(d0) / (p.Xq + Xe)
        - p.Xd_prime * Vtq0 / Vt0 * V * math.sin(d0) / (p.Xd_prime + Xe),
        "K6": Vtq0 / Vt0 * Xe / (p.Xd_prime + Xe),
    }


@pytest.mark.parametrize("P", [0.2, 0.6, 0.9])
@pytest.mark.parametrize("D", [0.0, 2.0])
def test_without_hvdc_the_model_is_the_heffron_phillips_smib(P, D):
    p = dataclasses.replace(P0, D=D)
    opts = om.ModelOptions(hvdc=False)
    op = om.solve_operating_point(p, om.OperatingConditions(P=P, Vt=1.0), opts)
    lin = om.linearize(op)
    K = heffron_phillips(p, op)
    w0 = p.omega0
    A_hp = np.array([
        [0.0, w0, 0.0, 0.0],
        [-K["K1"] / p.M, -p.D / p.M, -K["K2"] / p.M, 0.0],
        [-K["K4"] / p.Td0_prime, 0.0, -1.0 / (K["K3"] * p.Td0_prime), 1.0 / p.Td0_prime],
        [-p.KA * K["K5"] / p.TA, 0.0, -p.KA * K["K6"] / p.TA, -1.0 / p.TA],
    ])
    assert lin.states == ("delta", "omega", "Eq_prime", "Efd")
    np.testing.assert_allclose(lin.A, A_hp, rtol=1e-9, atol=1e-9)
    ev = np.sort_complex(np.linalg.eigvals(A_hp))
    np.testing.assert_allclose(np.sort_complex(om.modal_analysis(lin).eigenvalues), ev, rtol=1e-8)
    # the PSS input enters only the exciter, with gain KA/TA
    np.testing.assert_allclose(lin.b("Upss"), [0, 0, 0, p.KA / p.TA], atol=1e-9)


def test_without_exciter_dynamics_the_swing_frequency_is_the_textbook_one():
    """KA = 0-like limit: with E'q frozen (huge T'do) the EM mode is sqrt(K1 w0 / M)."""
    p = dataclasses.replace(P0, Td0_prime=1e9, KA=1e-9)
    opts = om.ModelOptions(hvdc=False)
    op = om.solve_operating_point(p, om.OperatingConditions(P=0.6), opts)
    m = om.modal_analysis(om.linearize(op))
    K1 = heffron_phillips(p, op)["K1"]
    assert m.em.imag == pytest.approx(math.sqrt(K1 * p.omega0 / p.M), rel=1e-6)
    assert m.freq_hz[m.em_index] == pytest.approx(m.em.imag / (2 * math.pi))


@pytest.mark.parametrize("opts", OPTION_SETS[:4], ids=lambda o: repr(o)[13:60])
def test_small_disturbance_nonlinear_follows_linear(opts):
    cond = unity_cond(om.LIGHT) if opts.inverter_target == "unity_pf" else om.LIGHT
    op = om.solve_operating_point(P0, cond, opts)
    lin = om.linearize(op)
    du = np.zeros(len(om.INPUTS))
    du[om.INPUTS.index("Pm")] = 1e-4
    u = tuple(op.u0 + du)
    sol = solve_ivp(lambda t, x: derivatives(tuple(x), u, P0, opts), (0, 4), op.x0,
                    t_eval=np.linspace(0, 4, 81), method="LSODA", rtol=1e-11, atol=1e-13)
    dx_nl = sol.y - op.x0[:, None]
    n, m = lin.B.shape
    Aug = np.zeros((n + 1, n + 1))
    Aug[:n, :n], Aug[:n, n] = lin.A, lin.B @ du
    dx_lin = np.array([expm(Aug * t)[:n, n] for t in sol.t]).T
    err = np.max(np.abs(dx_nl[I_DELTA] - dx_lin[I_DELTA]))
    assert err < 1e-2 * np.max(np.abs(dx_lin[I_DELTA]))


def test_modal_quantities_are_consistent():
    op = om.solve_operating_point(P0, om.LIGHT)
    lin = om.linearize(op)
    m = om.modal_analysis(lin)
    np.testing.assert_allclose(m.participation.sum(axis=0), 1.0)
    np.testing.assert_allclose(m.left @ m.right, np.eye(len(m.eigenvalues)), atol=1e-10)
    np.testing.assert_allclose(lin.A @ m.right, m.right * m.eigenvalues, atol=1e-8)
    np.testing.assert_allclose(m.freq_hz, np.abs(m.eigenvalues.imag) / (2 * np.pi))
    k = m.em_index
    assert m.eigenvalues[k].imag > 0
    assert set(m.dominant_states(k)) == {"delta", "omega"}
    # no other oscillatory mode has more delta+omega participation
    score = m.participation[I_DELTA] + m.participation[I_OMEGA]
    assert score[k] == max(score[m.eigenvalues.imag >= 0])


def test_em_mode_is_found_by_participation_not_by_largest_imaginary_part():
    """A fast, lightly damped non-EM oscillation (a detuned exciter) must not be chosen."""
    p = dataclasses.replace(P0, KA=400.0, TA=0.2)
    op = om.solve_operating_point(p, om.LIGHT, om.ModelOptions(hvdc=False))
    m = om.modal_analysis(om.linearize(op))
    upper = m.eigenvalues.imag > 0
    assert upper.sum() >= 2, "this parameter set should give two oscillatory modes"
    k_maxim = int(np.argmax(np.where(upper, m.eigenvalues.imag, -np.inf)))
    assert m.em_index != k_maxim
    assert set(m.dominant_states(m.em_index)) == {"delta", "omega"}


def test_linearize_takes_only_the_point_and_the_removed_forms_name_the_new_call():
    """Issue 22: ``linearize(params, op, options)`` and ``jacobians(params, op)`` are gone;
    the options come from the point, and an old form raises CallFormError (a TypeError)
    naming ``linearize(op)`` / ``jacobians(op)``."""
    opts = om.ModelOptions(converter_frame="network")
    op = om.solve_operating_point(P0, om.LIGHT, opts)
    lin = om.linearize(op)
    assert lin.op is op and "Vdc" in lin.states
    assert om.linearize(om.solve_operating_point(P0, om.LIGHT, om.ModelOptions(hvdc=False))).states \
        == tuple(s for s in om.STATES if s != "Vdc")        # the options came from the point
    for old in (lambda: om.linearize(P0, op), lambda: om.linearize(P0, op, opts),
                lambda: om.linearize(op, options=opts)):
        with pytest.raises(om.CallFormError, match=r"call linearize\(op\)") as err:
            old()
        assert isinstance(err.value, TypeError)
    with pytest.raises(om.CallFormError, match=r"params first was removed.*call linearize\(op\)"):
        om.linearize(P0)
    with pytest.raises(om.CallFormError, match="needs an OperatingPoint .* got ModelOptions"):
        om.linearize(opts)
    with pytest.raises(om.CallFormError, match=r"call jacobians\(op\)"):
        jacobians(P0, op)
    assert list(inspect.signature(om.linearize).parameters) == ["op"]


def test_named_indices_match_the_names():
    assert [om.STATES[i] for i in (I_DELTA, I_OMEGA, I_EQ, I_EFD, I_VDC)] == list(om.STATES)
    assert (om.INPUTS[I_M1], om.INPUTS[I_M2], om.INPUTS[I_VREF]) == ("M1", "M2", "Vref")
    op = om.solve_operating_point(P0, om.LIGHT)
    assert op.x0[I_OMEGA] == 0.0 and op.x0[I_VDC] == P0.Vdc_ref
    assert op.u0[I_M2] == op.u["M2"]


def test_ka_zero_is_manual_excitation_with_a_steady_state():
    op = om.solve_operating_point(dataclasses.replace(P0, KA=0.0), om.LIGHT)
    assert op.residual() <= 1e-10 and op.u["Efd_ref"] == op.x["Efd"]


def test_public_names_exist_and_internals_stay_in_their_modules():
    for name in om.__all__:
        assert hasattr(om, name), name
    assert "network" not in om.__all__ and "jacobians" not in om.__all__
    assert callable(om.sweep) and callable(om.fig3_sweep)
    from owpp_model.controllers.pretrain import pretrained_controller

    assert om.pretrained_controller is pretrained_controller


@pytest.mark.parametrize("name, value", [("X3", 5e-324), ("D", 1e200), ("VB", 1e200),
                                         ("KA", float("nan")), ("M", True), ("Xd", -1.0),
                                         ("Cdc", float("inf")), ("KA", "140")])
def test_parameters_outside_their_physical_range_raise_a_named_error(name, value):
    """Extremes gave OverflowError or NaN results before (issue 13 item 7)."""
    with pytest.raises(om.ParameterError, match=rf"SystemParams\.{name}"):
        dataclasses.replace(P0, **{name: value})


def test_the_parameter_ranges_hold_the_defaults_and_both_dc_link_readings():
    for f in dataclasses.fields(om.SystemParams):
        lo, hi = om.PARAM_RANGES[f.name]
        assert lo <= getattr(P0, f.name) <= hi
    for cdc in om.DC_LINK_PRESETS.values():
        dataclasses.replace(P0, Cdc=cdc)
