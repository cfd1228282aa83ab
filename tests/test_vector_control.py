"""The vector-controlled inverter (ModelOptions(converter_control="vector")).

Checks the complex-step Jacobians against finite differences, the operating point (PLL locked
to the PCC, integrators at the references), the PLL re-locking after a step, the DC-voltage
control after a wind-power step, the limit of a very fast PLL and current loop (an ideal current
source derived here independently), and the named errors.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import owpp_model as om
from owpp_model.model import vector_control as vcm
from owpp_model.model.dynamics import derivatives
from owpp_model.model.linear import jacobians
from owpp_model.model.options import VectorControl
from owpp_model.model.param_checks import ParameterError
from owpp_model.model.params import HEAVY, LIGHT
from owpp_model.model.variables import STATES, VECTOR_INPUTS, VECTOR_STATES

P0 = om.SystemParams()
VEC = om.ModelOptions(converter_control="vector")
DAMPED = replace(P0, D=10.0)       # the EM mode is unstable without damping (as in the paper)


def _op(cond=LIGHT, params=P0, options=VEC):
    return om.solve_operating_point(params, cond, options)


OPTION_SETS = {
    "defaults": VEC,
    "unity_pf": om.ModelOptions(converter_control="vector", inverter_target="unity_pf"),
    "constant_impedance": om.ModelOptions(converter_control="vector",
                                          wind_model="constant_impedance"),
    "fast_loops": om.ModelOptions(converter_control="vector",
                                  vector=VectorControl(f_pll=50.0, T_i=1e-3, f_dc=10.0)),
}


@pytest.mark.parametrize("cond", [LIGHT, HEAVY], ids=["light", "heavy"])
@pytest.mark.parametrize("opts", list(OPTION_SETS))
def test_jacobians_match_finite_differences(cond, opts) -> None:
    op = _op(cond, options=OPTION_SETS[opts])
    A, B, _C, _D = jacobians(op)
    x0, u0 = list(op.x0), list(op.u0)
    h = 1e-6

    def f(x, u):
        return np.array(derivatives(tuple(x), tuple(u), op.params, op.options))

    Afd = np.empty_like(A)
    for j in range(len(x0)):
        xp, xm = list(x0), list(x0)
        xp[j] += h
        xm[j] -= h
        Afd[:, j] = (f(xp, u0) - f(xm, u0)) / (2 * h)
    Bfd = np.empty_like(B)
    for j in range(len(u0)):
        up, um = list(u0), list(u0)
        up[j] += h
        um[j] -= h
        Bfd[:, j] = (f(x0, up) - f(x0, um)) / (2 * h)
    scale = np.maximum(1.0, np.abs(np.hstack([A, B])).max(axis=1, keepdims=True))
    assert np.abs(A - Afd).max(initial=0) / scale.min() < 1e-5
    assert (np.abs(A - Afd) <= 1e-6 * scale).all()
    assert (np.abs(B - Bfd) <= 1e-6 * scale).all()
    # M2 and delta2 are inert under vector control: zero columns
    assert not B[:, 2].any() and not B[:, 3].any()


@pytest.mark.parametrize("cond", [LIGHT, HEAVY], ids=["light", "heavy"])
def test_operating_point_pll_locked_and_integrators_at_references(cond) -> None:
    op = _op(cond)
    assert op.options.state_vector() == STATES + VECTOR_STATES
    assert op.residual() <= 1e-10
    assert op.x["theta_pll"] == pytest.approx(op.extra["theta_m"], abs=1e-14)
    assert abs(op.y["vq_pll"]) < 1e-12
    assert op.x["x_pll"] == 0.0
    assert op.x["x_dc"] == op.x["i2d"] and op.x["x_ac"] == op.x["i2q"]
    # the active current delivers the wind power at |Vm| = 1 (lossless link)
    assert op.x["i2d"] * op.y["Vm"] == pytest.approx(cond.Pw, rel=1e-12)
    assert op.y["Vm"] == pytest.approx(VEC.Vm_ref, abs=1e-12)
    # the same network steady state as the paper's open-loop model
    op_ol = om.solve_operating_point(P0, cond)
    for k in ("delta", "Eq_prime", "Efd"):
        assert op.x[k] == pytest.approx(op_ol.x[k], rel=1e-12)
    assert op.u["M2"] == pytest.approx(op_ol.u["M2"], rel=1e-12)


def test_pll_stays_locked_in_steady_state_and_relocks_after_a_step() -> None:
    op = _op(params=DAMPED)
    still = om.simulate(op, om.Scenario(events=[], t_end=2.0))
    assert still.status == "ok"
    assert np.abs(still.y["vq_pll"]).max() < 1e-9
    assert np.abs(still.y["Vdc"] - 2.0).max() < 1e-9
    sc = om.Scenario(events=[om.Step(t=0.5, input="Pw", value=0.1)], t_end=20.0)
    res = om.simulate(op, sc)
    assert res.status == "ok"
    vq = res.y["vq_pll"]
    assert np.abs(vq).max() > 1e-4               # the step moves the PCC angle away ...
    assert np.abs(vq[-50:]).max() < 1e-2 * np.abs(vq).max()   # ... the PLL catches up again
    assert res.y["Vm"][-1] == pytest.approx(VEC.Vm_ref, abs=1e-4)   # AC-voltage control


def test_dc_voltage_control_holds_vdc_after_a_wind_step() -> None:
    sc = om.Scenario(events=[om.Step(t=1.0, input="Pw", value=-0.1)], t_end=20.0)
    vec = om.simulate(_op(params=DAMPED), sc)
    ol = om.simulate(om.solve_operating_point(DAMPED, LIGHT), sc)
    assert vec.status == ol.status == "ok"
    dev = np.abs(vec.y["Vdc"] - P0.Vdc_ref)
    assert dev.max() > 1e-6                      # the step does disturb the link ...
    assert dev[-1] < 1e-3 * dev.max()           # ... and the PI brings Vdc back to Vdc_ref
    assert vec.y["Phvdc"][-1] == pytest.approx(LIGHT.Pw - 0.1, abs=1e-5)
    # without DC-voltage control (the paper's converter) Vdc settles elsewhere
    assert abs(ol.y["Vdc"][-1] - P0.Vdc_ref) > 100 * dev[-1]


def _ideal_em(op: om.OperatingPoint) -> complex:
    """EM mode of the ideal current-source model: the PLL angle *is* the PCC angle and the
    current *is* its reference (T_i -> 0, PLL infinitely fast), solved as algebraic equations
    (Newton on theta, i2d, i2q) around the 7 slow states, linearised by central differences."""
    p, o = op.params, op.options
    g = vcm.gains(p, o)
    u = tuple(op.u0)
    slow = [0, 1, 2, 3, 4, 9, 10]   # delta omega Eq' Efd Vdc x_dc x_ac

    def algebraic(xs, z):
        x = list(op.x0)
        for k, v in zip(slow, xs, strict=True):
            x[k] = v
        x[5], x[6], x[7], x[8] = z[0], 0.0, z[1], z[2]
        n = vcm.network(x[0], x[2], x[4], x[5], x[7], x[8], u[0], u[4], u[5], p, o)
        e_ac = o.Vm_ref - n["Vm"]
        r = np.array([n["vq"], g.Kp_dc * (x[4] - p.Vdc_ref) + x[9] - x[7],
                      g.Kp_ac * e_ac + x[10] - x[8]])
        return r, x

    def rates(xs):
        z = np.array([op.x["theta_pll"], op.x["i2d"], op.x["i2q"]])
        for _ in range(30):
            r, _x = algebraic(xs, z)
            Jz = np.empty((3, 3))
            for j in range(3):
                dz = np.zeros(3)
                dz[j] = 1e-7
                Jz[:, j] = (algebraic(xs, z + dz)[0] - r) / 1e-7
            step = np.linalg.solve(Jz, r)
            z = z - step
            if np.abs(step).max() < 1e-14:
                break
        _r, x = algebraic(xs, z)
        f = vcm.derivatives(tuple(x), u, p, o)
        return np.array([f[k] for k in slow])

    xs0 = np.array([op.x0[k] for k in slow])
    A = np.empty((7, 7))
    for j in range(7):
        d = np.zeros(7)
        d[j] = 1e-6
        A[:, j] = (rates(xs0 + d) - rates(xs0 - d)) / 2e-6
    lam = np.linalg.eigvals(A)
    osc = lam[(lam.imag > 1.0) & (lam.imag < 10.0) & (lam.real > -5.0)]   # the EM mode, ~0.6 Hz
    assert osc.size == 1
    return complex(osc[0])


@pytest.mark.parametrize("cond", [LIGHT, HEAVY], ids=["light", "heavy"])
def test_fast_pll_and_current_loop_approach_the_ideal_current_source(cond) -> None:
    errs = []
    for f_pll, T_i in ((10.0, 5e-3), (50.0, 1e-3), (300.0, 1e-4)):
        o = om.ModelOptions(converter_control="vector",
                            vector=VectorControl(f_pll=f_pll, T_i=T_i))
        op = _op(cond, options=o)
        em = om.modal_analysis(om.linearize(op)).em
        errs.append(abs(em - _ideal_em(op)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 2e-5 * abs(_ideal_em(_op(cond)))   # 3e-5 / 3.9 rad/s measured


def test_selection_ranks_the_inputs_vector_control_has() -> None:
    lin = om.linearize(_op())
    assert "M2" not in lin.inputs and "delta2" not in lin.inputs
    assert lin.inputs[-3:] == VECTOR_INPUTS
    meas = om.pbh_measures(lin, om.modal_analysis(lin).em)
    assert meas.inputs == ("M1", "delta1", "Pw", "Qw", "Upss", "id_sup", "iq_sup", "Vdc_sup")
    ctrl = dict(zip(meas.inputs, meas.controllability, strict=True))
    assert ctrl["id_sup"] > 1e-4 and ctrl["iq_sup"] > 1e-4 and ctrl["Vdc_sup"] > 1e-4
    ranking = om.rank_pairs(meas)
    assert {i for i, _o in ranking.pairs} <= set(meas.inputs)


def test_a_damping_controller_on_a_supplementary_current() -> None:
    op = _op()
    lin = om.linearize(op)
    ll = om.design_lead_lag(lin, input="iq_sup", output="omega", zeta=0.1)
    res = om.simulate(op, om.Scenario(events=[om.Step(t=0.5, input="Pm", value=0.02)],
                                      t_end=10.0), controller=ll)
    assert res.status == "ok"
    assert np.abs(res.y["u"]).max() > 0.0
    free = om.simulate(op, om.Scenario(events=[om.Step(t=0.5, input="Pm", value=0.02)],
                                       t_end=10.0))
    swing = lambda r: np.abs(r.y["omega"][-200:]).max()   # noqa: E731
    assert swing(res) < swing(free)          # the unstable EM mode is damped


def test_named_errors() -> None:
    with pytest.raises(ParameterError, match="hvdc=True"):
        om.ModelOptions(hvdc=False, converter_control="vector")
    with pytest.raises(ParameterError, match="converter_control"):
        om.ModelOptions(converter_control="pll")
    with pytest.raises(ParameterError, match="T_i"):
        VectorControl(T_i=0.0)
    with pytest.raises(ParameterError, match="VectorControl"):
        om.ModelOptions(converter_control="vector", vector={"T_i": 0.01})
    op = _op()
    with pytest.raises(om.ScenarioError, match="vector control"):
        om.simulate(op, om.Scenario(events=[om.Step(t=0.1, input="M2", value=0.01)], t_end=1.0))
    with pytest.raises(om.ScenarioError, match="vector control"):
        om.simulate_batch([op], [om.Scenario(events=[om.Step(t=0.1, input="delta2", value=0.01)],
                                             t_end=1.0)])


def test_default_options_are_the_open_loop_model() -> None:
    o = om.ModelOptions()
    assert o.converter_control == "open_loop" and not o.vector_control
    assert o.state_vector() == STATES and len(_op(options=o).x0) == 5
    assert om.ModelOptions(converter_control="open_loop") == o
    assert math.isinf(__import__("owpp_model.simulation.nonlinear",
                                 fromlist=["substeps"]).substeps(o))


def test_current_limit_priority_is_reactive_first() -> None:
    assert vcm.limit_references(0.5, 0.3, 1.5) == (0.5, 0.3, False)
    i_d, iq, hit = vcm.limit_references(2.0, 1.0, 1.5)
    assert hit and iq == 1.0 and i_d == pytest.approx(math.sqrt(1.5**2 - 1.0))
    assert vcm.limit_references(1.0, -2.0, 1.5) == (0.0, -1.5, True)


def test_current_limit_holds_through_a_pcc_fault_and_is_reported() -> None:
    sc = om.Scenario(events=[om.Fault(t=1.0, location="pcc", cycles=5.0)], t_end=6.0)
    free = om.simulate(_op(params=DAMPED), sc)
    lim = om.ModelOptions(converter_control="vector", I_max=1.5)
    res = om.simulate(_op(params=DAMPED, options=lim), sc)
    assert free.status == res.status == "ok"
    assert free.y["I2"].max() > 5.0              # 5.8 pu without a limit
    assert res.y["I2"].max() <= 1.5 * (1 + 1e-12)
    on = res.y["fault"] > 0
    # at the limit during the fault, once the current loop (T_i = 5 ms) has followed
    assert np.allclose(res.y["I2"][on][4:], 1.5, atol=1e-3)
    assert (res.y["I2_limit"][on][1:] == 1.0).all()
    t_lim = res.metrics["time_at_current_limit_s"]
    assert 0.1 <= t_lim < 1.0                     # the fault (0.1 s) and the recovery
    assert free.metrics["time_at_current_limit_s"] == 0.0 and "I2_limit" not in free.y


def test_current_limit_errors() -> None:
    with pytest.raises(ParameterError, match="needs converter_control='vector'"):
        om.ModelOptions(I_max=1.5)
    with pytest.raises(ParameterError, match="I_max"):
        om.ModelOptions(converter_control="vector", I_max=-1.0)
    lim = om.ModelOptions(converter_control="vector", I_max=1.2)
    with pytest.raises(om.InfeasibleOperatingPointError, match="current limit"):
        _op(HEAVY, options=lim)                   # the heavy point needs |I2| = 1.36 pu


def test_batched_runs_equal_single_runs_bit_for_bit() -> None:
    """Vector control with and without the current limit, steps, faults and a controller on a
    supplementary current: ``simulate_batch`` gives what ``simulate`` gives, bit for bit."""
    for o in (VEC, om.ModelOptions(converter_control="vector", I_max=1.5, Efd_max=4.0)):
        ops = [_op(LIGHT, DAMPED, o), _op(replace(LIGHT, Pw=0.7), DAMPED, o)]
        lin = om.linearize(ops[0])
        ll = om.design_lead_lag(lin, input="iq_sup", output="omega", zeta=0.1)
        scs = [om.Scenario(events=[om.Fault(t=0.503, location="pcc", cycles=5.0)], t_end=3.0),
               om.Scenario(events=[om.Step(t=0.2, input="Pw", value=-0.1),
                                   om.Fault(t=1.0, location="infinite_bus", cycles=3.0)],
                           t_end=3.0)]
        ctrls = [ll, None]
        batch = om.simulate_batch(ops, scs, ctrls)
        for k in range(2):
            single = om.simulate(ops[k], scs[k], ctrls[k])
            run = batch.run(k)
            assert run.status == single.status == "ok"
            assert np.array_equal(run.t, single.t)
            for name, v in single.y.items():
                assert np.array_equal(run.y[name], v), (o, k, name)
            assert run.metrics == single.metrics
        if o.current_limit:
            assert batch.run(0).y["I2_limit"].max() == 1.0     # the limit acted in the fault


def test_unity_pf_target_is_held_by_reactive_power_control() -> None:
    o = om.ModelOptions(converter_control="vector", inverter_target="unity_pf")
    op = _op(params=DAMPED, options=o)
    assert op.residual() <= 1e-10 and abs(op.y["Qhvdc"]) < 1e-12
    res = om.simulate(op, om.Scenario(events=[om.Step(t=0.5, input="Pw", value=-0.2)],
                                      t_end=15.0))
    assert res.status == "ok"
    assert np.abs(res.y["Qhvdc"]).max() > 1e-3          # the step disturbs Q ...
    assert abs(res.y["Qhvdc"][-1]) < 1e-4                # ... the Q controller brings it back
    assert abs(res.y["Vm"][-1] - op.y["Vm"]) > 1e-3      # while |Vm| is free to move
