"""The exciter: field-voltage setpoint, manual excitation (KA = 0), the non-windup ceiling."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.controllers.pretrain.weights import cache_key, canonical
from owpp_model.model.dynamics import exciter_limit
from owpp_model.model.equilibrium import ExciterCeilingError
from owpp_model.model.options import EXCITER_CEILING_EXAMPLE
from owpp_model.model.param_checks import ExciterSettingError
from owpp_model.model.variables import I_EFD
from owpp_model.simulation.batched import simulate_batch
from owpp_model.simulation.exciter import EXCITER_SIGNAL, time_at_limit

LO, HI = EXCITER_CEILING_EXAMPLE
CEILING = om.ModelOptions(Efd_min=LO, Efd_max=HI)
PCC_FAULT = om.Scenario((om.scenarios.Fault(1.0, "pcc", 5.0),), t_end=4.0, name="pcc 0.1 s")
"""A bolted PCC fault of 5 cycles at 50 Hz = 0.1 s."""


def _manual(cond: om.OperatingConditions = om.LIGHT) -> om.OperatingPoint:
    return om.solve_operating_point(dataclasses.replace(om.SystemParams(), KA=0.0), cond)


def test_the_setpoints_are_the_terminal_and_the_field_voltage_and_balance_the_exciter() -> None:
    op = om.solve_operating_point(om.SystemParams(), om.HEAVY)
    assert op.u["Vref"] == om.HEAVY.Vt and op.u["Efd_ref"] == op.x["Efd"]
    assert op.u0.shape == (len(om.INPUTS),) == (10,)
    rates = om.derivatives(tuple(op.x0), tuple(op.u0), op.params, op.options)
    assert abs(rates[I_EFD]) < 1e-10 and op.residual() < 1e-10


@pytest.mark.parametrize("cond", [om.LIGHT, om.HEAVY])
def test_ka_zero_is_manual_excitation_through_the_whole_analysis(cond) -> None:
    op = _manual(cond)
    assert op.residual() < 1e-10 and op.u["Efd_ref"] == op.x["Efd"] > 0.5
    lin = om.linearize(op)
    i = lin.states.index("Efd")
    TA = op.params.TA
    # dEfd/dt = (Efd_ref - Efd)/TA: nothing but Efd and its setpoint moves the field
    np.testing.assert_array_equal(lin.A[i], np.where(np.arange(len(lin.states)) == i, -1 / TA, 0.0))
    np.testing.assert_array_equal(
        lin.B[i], [1 / TA if n == "Efd_ref" else 0.0 for n in lin.inputs])
    modes = om.modal_analysis(lin)
    assert modes.em_index is not None and np.isclose(modes.eigenvalues, -1 / TA, rtol=1e-9).any()
    # manual excitation is the AVR with a vanishing gain (the form is continuous in KA)
    tiny = om.solve_operating_point(dataclasses.replace(om.SystemParams(), KA=1e-9), cond)
    m2 = om.modal_analysis(om.linearize(tiny))
    assert m2.eigenvalues[m2.em_index] == pytest.approx(modes.eigenvalues[modes.em_index], abs=1e-8)


def test_the_jacobian_at_ka_zero_matches_finite_differences() -> None:
    op = _manual(om.HEAVY)
    A, B, _, _ = om.model.linear.jacobians(op)
    z0 = np.concatenate([op.x0, op.u0])
    nx, h = len(om.STATES), 1e-6
    for k in range(len(z0)):
        zp, zm = z0.copy(), z0.copy()
        zp[k] += h
        zm[k] -= h
        f = [np.array(om.derivatives(tuple(z[:nx]), tuple(z[nx:]), op.params, op.options))
             for z in (zp, zm)]
        col = A[:, k] if k < nx else B[:, k - nx]
        np.testing.assert_allclose(col, (f[0] - f[1]) / (2 * h), rtol=1e-6, atol=1e-6)


def test_manual_excitation_holds_efd_exactly_through_a_fault_single_and_batched() -> None:
    op = _manual(om.HEAVY)
    r = om.simulate(op, PCC_FAULT)
    assert r.status == "ok" and np.all(r.y["Efd"] == op.x["Efd"])
    b = simulate_batch([op], [PCC_FAULT]).run(0)
    assert all(np.array_equal(r.y[k], b.y[k]) for k in r.y) and r.metrics == b.metrics


@pytest.mark.parametrize("change,words", [
    ({"KA": -1.0}, ("exciter gain", "[0, 10000]", "manual excitation")),
    ({"KA": 2e4}, ("exciter gain", "[0, 10000]")),
    ({"TA": 0.0}, ("exciter time constant", "[0.0001, 10]")),
    ({"TA": math.nan}, ("TA must be a finite number",)),
])
def test_a_bad_exciter_parameter_is_a_named_error_naming_its_limit(change, words) -> None:
    with pytest.raises(ExciterSettingError) as err:
        dataclasses.replace(om.SystemParams(), **change)
    assert isinstance(err.value, ValueError) and "internal check" not in str(err.value)
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("kw,words", [
    ({"Efd_min": 2.0, "Efd_max": 1.0}, ("Efd_min = 2 pu must lie below", "Efd_max = 1 pu")),
    ({"Efd_max": math.inf}, ("finite field voltage in [-100, 100] pu",)),
    ({"Efd_min": -500.0}, ("Efd_min = -500.0",)),
])
def test_a_ceiling_no_exciter_can_have_is_refused(kw, words) -> None:
    with pytest.raises(ExciterSettingError) as err:
        om.ModelOptions(**kw)
    for w in words:
        assert w in str(err.value)


def test_a_ceiling_below_the_steady_field_voltage_is_an_infeasible_point() -> None:
    efd = om.solve_operating_point(om.SystemParams(), om.LIGHT).x["Efd"]      # 1.079 pu
    with pytest.raises(ExciterCeilingError) as err:
        om.solve_operating_point(om.SystemParams(), om.LIGHT, om.ModelOptions(Efd_max=1.0))
    assert isinstance(err.value, om.InfeasibleOperatingPointError)
    assert f"Efd = {efd:.3g} pu" in str(err.value) and "Efd_max = 1 pu" in str(err.value)
    with pytest.raises(ExciterCeilingError, match="below the exciter's lower limit Efd_min = 1.5"):
        om.solve_operating_point(om.SystemParams(), om.LIGHT, om.ModelOptions(Efd_min=1.5))


def test_the_limit_rule_stops_only_a_rate_pushing_outwards_and_numpy_agrees() -> None:
    cases = [(7.0, 5.0, 0.0), (7.0, -5.0, -5.0), (3.0, 5.0, 5.0), (-6.4, -1.0, 0.0),
             (-6.4, 1.0, 1.0), (7.5, 1.0, 0.0)]
    for efd, rate, want in cases:
        assert exciter_limit(efd, rate, LO, HI) == want
    got = exciter_limit(np.array([c[0] for c in cases]), np.array([c[1] for c in cases]), LO, HI, np)
    np.testing.assert_array_equal(got, [c[2] for c in cases])
    assert exciter_limit(1e300, 1.0, -math.inf, math.inf) == 1.0


def test_the_ceiling_holds_efd_through_a_pcc_fault_and_is_reported() -> None:
    free = om.simulate(om.solve_operating_point(om.SystemParams(), om.HEAVY), PCC_FAULT)
    assert free.y["Efd"].max() > 60.0 and free.y["Efd"].min() < -50.0     # what the fault does
    assert EXCITER_SIGNAL not in free.y and free.metrics["time_at_exciter_limit_s"] == 0.0
    op = om.solve_operating_point(om.SystemParams(), om.HEAVY, CEILING)
    r = om.simulate(op, PCC_FAULT)
    efd, flag = r.y["Efd"], r.y[EXCITER_SIGNAL]
    assert r.status == "ok" and LO <= efd.min() and efd.max() <= HI
    assert efd.max() == HI and efd.min() == LO                            # it does act
    np.testing.assert_array_equal(flag, np.where(efd >= HI, 1.0, np.where(efd <= LO, -1.0, 0.0)))
    t_lim = r.metrics["time_at_exciter_limit_s"]
    assert 0.05 < t_lim < PCC_FAULT.t_end and t_lim == time_at_limit(r.t, flag)
    # batched: the same run bit for bit, beside a run without a fault
    b = simulate_batch([op, op], [PCC_FAULT, om.scenarios.step_Pm(0.05, t_end=4.0)])
    b0 = b.run(0)
    assert set(b0.y) == set(r.y) and all(np.array_equal(r.y[k], b0.y[k]) for k in r.y)
    assert b0.metrics == r.metrics and b.run(1).metrics["time_at_exciter_limit_s"] == 0.0


def test_the_limit_does_not_wind_up_efd_leaves_it_as_soon_as_the_rate_turns() -> None:
    op = om.solve_operating_point(om.SystemParams(), om.HEAVY, CEILING)
    r = om.simulate(op, PCC_FAULT)
    y, u = r.y, op.u0
    left = 0
    for i in range(len(r.t) - 1):
        if y["Efd"][i] != HI or r.t[i + 1] <= r.t[i]:
            continue
        x = (y["delta"][i], y["omega"][i], y["Eq_prime"][i], y["Efd"][i], y["Vdc"][i])
        rate = om.derivatives(x, tuple(u), op.params, op.options,
                              "pcc" if y["fault"][i] else None)[I_EFD]
        if rate < 0.0:                  # the unlimited exciter now lowers Efd: so does the limited
            assert y["Efd"][i + 1] < HI
            left += 1
    assert left >= 1


def test_the_linear_model_is_the_unlimited_one_and_old_cache_keys_stay() -> None:
    a = om.linearize(om.solve_operating_point(om.SystemParams(), om.LIGHT))
    b = om.linearize(om.solve_operating_point(om.SystemParams(), om.LIGHT, CEILING))
    np.testing.assert_array_equal(a.A, b.A)
    np.testing.assert_array_equal(a.B, b.B)
    # the ceiling fields are absent from a key while off, present once set
    assert "Efd_max" not in canonical(om.ModelOptions())
    assert cache_key({"o": om.ModelOptions()}) != cache_key({"o": CEILING})


def test_a_step_of_the_manual_field_voltage_setpoint_moves_efd_by_the_step() -> None:
    op = _manual(om.HEAVY)
    sc = om.Scenario((om.scenarios.Step(0.0, "Efd_ref", 0.05),), t_end=1.0, name="dEfd_ref")
    r = om.simulate(op, sc)
    # TA dEfd/dt = Efd_ref - Efd: a first-order lag to the new setpoint, which RK4 steps
    # exactly by its stability polynomial R(z), z = -dt/TA, per step
    z = -sc.dt / op.params.TA
    R = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
    k = np.round(r.t / sc.dt)
    want = op.x["Efd"] + 0.05 * (1.0 - R**k)
    np.testing.assert_allclose(r.y["Efd"], want, rtol=0, atol=1e-12)
