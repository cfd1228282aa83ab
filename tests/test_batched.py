"""Batched nonlinear simulation (issue 14, item 2): every run equals the single-run simulate."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.controllers import design_pss
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.batched import simulate_batch
from owpp_model.simulation.batched_controllers import LeadLagBatch, UnsupportedBatchControllerError
from owpp_model.simulation.batched_result import BatchInputError
from owpp_model.simulation.result import Cancelled

P0 = om.SystemParams()
TOL = 1e-9
T_END = 12.0


def _point(cond: om.OperatingConditions, **change: float) -> om.OperatingPoint:
    return om.solve_operating_point(P0, dataclasses.replace(cond, **change))


@pytest.fixture(scope="module")
def batch():
    """(ops, scenarios, controllers, batch result): light/heavy-like points, two fault locations,
    fault durations on and off the step grid, one long enough to slip, none/lead-lag/PSS."""
    heavy, light = _point(om.HEAVY), _point(om.LIGHT)
    heavy2, light2 = _point(om.HEAVY, Pw=1.15, Qw=0.35), _point(om.LIGHT, P=0.45, Pw=0.85)
    lin = om.linearize(heavy)
    ll = om.design_lead_lag(lin, "M2", "delta")
    ll1 = om.LeadLagController("M2", "delta", ll.K, ll.Tw, ll.T1, ll.T2, stages=((ll.T1, ll.T2),))
    pss_w, pss_pe = design_pss(lin, "omega"), design_pss(om.linearize(light), "Pe")
    F, St = om.Fault, om.Step
    cases = [   # (op, events, controller)
        (heavy, (St(0.0, "Pm", 0.05), F(6.0, "infinite_bus", 7.0)), ll),        # paper-like, on grid
        (light, (F(1.0, "pcc", 5.0),), None),                                    # open loop slips later
        (heavy2, (F(2.003, "infinite_bus", 9.3),), pss_w),                      # off-grid start, end
        (light2, (F(1.5, "pcc", 11.7), St(4.005, "M2", 0.01)), ll1),            # 1 stage, M2 step mid-step
        (heavy, (F(1.0, "infinite_bus", 30.0),), None),                          # long fault: pole slip
        (light, (St(0.0, "Pm", 0.05), F(3.0, "infinite_bus", 6.1)), pss_pe),    # PSS on Pe (network output)
        (heavy2, (F(1.0, "infinite_bus", 40.0),), ll),                           # too long even with control
        (light2, (St(0.5, "Pw", -0.05), F(2.0, "pcc", 8.0)), dataclasses.replace(ll, Ts=0.02)),
    ]
    ops = [c[0] for c in cases]
    scs = [S.Scenario(c[1], t_end=T_END, name=f"case{k}") for k, c in enumerate(cases)]
    ctrls = [c[2] for c in cases]
    return ops, scs, ctrls, simulate_batch(ops, scs, ctrls)


def _max_diff(a: om.SimResult, b: om.SimResult) -> dict[str, float]:
    assert a.t.shape == b.t.shape and a.y.keys() == b.y.keys()
    out = {"t": float(np.max(np.abs(a.t - b.t)))}
    out.update({k: float(np.max(np.abs(a.y[k] - b.y[k]))) for k in a.y})
    return out


def _same_metrics(a: dict[str, float], b: dict[str, float]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        assert (math.isnan(x) and math.isnan(y)) or x == y or abs(x - y) <= TOL * max(1.0, abs(x)), k


def test_the_batch_covers_what_it_claims(batch):
    ops, scs, ctrls, res = batch
    assert len(res) == 8 and {"ok", "pole_slip"} <= set(res.status)
    assert {type(c).__name__ for c in ctrls} == {"NoneType", "LeadLagController", "PSSController"}
    assert res.status[4] == "pole_slip"          # the long fault without a controller slips a pole
    assert any(res.metrics[k].get("time_at_limit_s", 0.0) > 0 for k in range(len(res)))
    assert len({op.conditions for op in ops}) == 4 and len({sc.events for sc in scs}) == 8
    n = res.n_samples[4]                          # padded with NaN beyond each run's samples
    assert n < res.t.shape[1] and np.isnan(res.t[4, n:]).all() and np.isnan(res.y["Pe"][4, n:]).all()
    assert np.isfinite(res.y["Pe"][4, :n]).all()


def test_every_run_equals_the_single_run(batch):
    ops, scs, ctrls, res = batch
    for k in range(len(res)):
        one = om.simulate(ops[k], scs[k], ctrls[k])
        got = res.run(k)
        assert (got.status, got.message) == (one.status, one.message), k
        diff = _max_diff(one, got)
        assert max(diff.values()) <= TOL, (k, diff)
        assert res.stop_time[k] == one.t[-1]           # pole-slip time (or t_end)
        _same_metrics(one.metrics, got.metrics)         # time at the limit, ITAE, damping...
        assert (got.scenario, got.controller) == (one.scenario, one.controller)


def test_without_actuator_limits_the_runs_equal_the_single_run(batch):
    ops, scs, ctrls, _ = batch
    ks = [0, 2, 3]
    res = simulate_batch([ops[k] for k in ks], [scs[k] for k in ks], [ctrls[k] for k in ks],
                         actuator_limits=False)
    for j, k in enumerate(ks):
        one = om.simulate(ops[k], scs[k], ctrls[k], actuator_limits=False)
        assert res.status[j] == one.status
        assert max(_max_diff(one, res.run(j)).values()) <= TOL
        _same_metrics(one.metrics, res.metrics[j])


def test_a_diverging_run_stops_alone(batch):
    ops, scs, ctrls, _ = batch
    light = ops[1]
    ll = om.design_lead_lag(om.linearize(light), "M2", "delta")
    wild = dataclasses.replace(ll, input="Upss", K=-ll.K * 100, u_max=1e6, u_min=-1e6)
    sc = S.step_Pm(0.01, t_end=3.0)
    runs = [(light, sc, wild), (ops[0], S.Scenario(scs[0].events[:1], t_end=3.0), ctrls[0])]
    res = simulate_batch(*zip(*runs, strict=True), actuator_limits=False)
    assert res.status == ["diverged", "ok"]
    for k, (op, sc_k, c) in enumerate(runs):
        one = om.simulate(op, sc_k, c, actuator_limits=False)
        assert (res.status[k], res.message[k]) == (one.status, one.message)
        assert max(_max_diff(one, res.run(k)).values()) <= TOL


def test_a_batch_whose_every_controller_fails_at_once_ends_cleanly(batch):
    ops, scs, _, _ = batch
    ll = om.design_lead_lag(om.linearize(ops[0]), "M2", "delta")
    broken = dataclasses.replace(ll, design={})
    broken._Dd = math.nan                      # a command that is not finite at the first sample
    res = simulate_batch(ops[:2], scs[:2], broken)
    one = om.simulate(ops[0], scs[0], broken)
    assert res.status == ["controller_fault"] * 2 and res.message[0] == one.message
    assert list(res.n_samples) == [0, 0] == [len(one.t)] * 2


def test_a_batch_of_one_equals_the_single_run(batch):
    ops, scs, ctrls, _ = batch
    res = simulate_batch(ops[3], scs[3], ctrls[3])
    one = om.simulate(ops[3], scs[3], ctrls[3])
    assert len(res) == 1 and res.status == [one.status]
    assert max(_max_diff(one, res.run(0)).values()) <= TOL


def test_a_model_without_the_hvdc_link_batches_too():
    o = om.ModelOptions(hvdc=False)
    ops = [om.solve_operating_point(P0, c, o) for c in (om.LIGHT, om.HEAVY)]
    pss = design_pss(om.linearize(ops[0]), "omega")
    scs = [S.fault("infinite_bus", 6.0, 1.0, 6.0), S.fault("pcc", 4.5, 1.02, 6.0)]
    res = simulate_batch(ops, scs, [pss, None])
    for k in range(2):
        one = om.simulate(ops[k], scs[k], [pss, None][k])
        assert res.status[k] == one.status
        assert max(_max_diff(one, res.run(k)).values()) <= TOL


def test_only_the_signals_asked_for_are_recorded(batch):
    ops, scs, ctrls, res = batch
    few = simulate_batch(ops[:3], scs[:3], ctrls[:3], signals=["Pe", "fault"], metrics=False)
    assert list(few.y) == ["Pe", "fault"] and few.metrics == [{}, {}, {}]
    for k in range(3):
        n = res.n_samples[k]
        assert np.array_equal(few.y["Pe"][k, :n], res.y["Pe"][k, :n])
    with_metrics = simulate_batch(ops[:1], scs[:1], ctrls[:1], signals=["Vt"])
    assert list(with_metrics.y) == ["delta", "omega", "Vt", "u", "u_cmd"]
    _same_metrics(with_metrics.metrics[0], res.metrics[0])
    with pytest.raises(BatchInputError, match=r"unknown signal\(s\) \['Q'\]: this model records"):
        simulate_batch(ops[:1], scs[:1], signals=["Q"])


def test_cancel_ends_the_running_runs_and_keeps_the_finished_ones(batch):
    ops, scs, ctrls, _ = batch

    class After:
        """Set after ``n`` looks (each look is one progress interval of simulated time)."""

        def __init__(self, n: int) -> None:
            self.n = n

        def is_set(self) -> bool:
            self.n -= 1
            return self.n < 0

    ks = [0, 4]
    res = simulate_batch([ops[k] for k in ks], [scs[k] for k in ks], [ctrls[k] for k in ks],
                         cancel=After(12))          # 12 x 0.25 s: cancelled at 3.25 s
    assert res.status == ["cancelled", "pole_slip"]
    one = om.simulate(ops[0], scs[0], ctrls[0], cancel=After(12))
    assert res.message[0] == one.message == "cancelled at t = 3.250 s"
    assert max(_max_diff(one, res.run(0)).values()) <= TOL and res.metrics[0] == one.metrics == {}


def test_progress_reports_fractions_and_may_cancel(batch):
    ops, scs, ctrls, full = batch
    seen: list[float] = []
    res = simulate_batch(ops[:2], scs[:2], ctrls[:2], progress=seen.append, metrics=False)
    assert seen[0] == 0.25 / T_END and seen[-1] == 1.0 and np.all(np.diff(seen) >= 0)
    assert len(seen) == T_END / 0.25 + 1 and res.status == full.status[:2]

    def stop_at_half(fraction: float) -> None:
        if fraction >= 0.5:
            raise Cancelled

    res = simulate_batch(ops[:2], scs[:2], ctrls[:2], progress=stop_at_half, metrics=False)
    assert res.status == ["cancelled", "cancelled"] and res.message[0] == "cancelled at t = 6.000 s"


@pytest.mark.parametrize("stages", [((0.3, 0.1),), ((0.3, 0.1), (0.2, 0.4)),
                                    ((0.3, 0.1), (0.2, 0.4), (0.5, 0.05))])
def test_the_batched_lead_lag_steps_like_each_controller(stages):
    rng = np.random.default_rng(1)
    ctrls = [om.LeadLagController("M2", "delta", K, 10.0, 1.0, 1.0, u_max=0.02, stages=stages,
                                  anti_windup=aw)
             for K, aw in ((2.0, True), (-0.7, True), (1.3, False))]
    mixed = [*ctrls, om.LeadLagController("M2", "delta", 1.0, 5.0, 0.2, 0.1)]   # default 2 stages
    bat = LeadLagBatch(mixed)
    for c in mixed:
        c.reset()
    for _ in range(300):
        y = rng.normal(0, 0.05, len(mixed))
        cmd = bat.step(y)
        u = np.clip(cmd, -0.02, 0.02)
        bat.applied(u)
        for j, c in enumerate(mixed):
            assert c.step(float(y[j])) == cmd[j]
            c.applied(float(u[j]))
    assert np.any(np.abs(cmd) > 0.02)           # the limit was hit, so anti-windup acted


def test_bad_batches_are_refused_with_a_sentence(batch):
    ops, scs, ctrls, _ = batch
    with pytest.raises(BatchInputError, match="as many operating points, scenarios and controllers"):
        simulate_batch(ops[:3], scs[:2])
    with pytest.raises(BatchInputError, match="3 ops, 3 scenarios, 2 controllers"):
        simulate_batch(ops[:3], scs[:3], ctrls[:2])
    with pytest.raises(BatchInputError, match="empty"):
        simulate_batch([], [])
    other = om.solve_operating_point(P0, om.HEAVY, om.ModelOptions(converter_frame="network"))
    with pytest.raises(BatchInputError,
                       match=r"one model: ops\[1\] .* other options than ops\[0\] \(in converter_frame\)"):
        simulate_batch([ops[0], other], scs[:2])
    stiffer = om.solve_operating_point(dataclasses.replace(P0, M=8.0), om.HEAVY)
    with pytest.raises(BatchInputError, match=r"other params than ops\[0\] \(in M\)"):
        simulate_batch([ops[0], stiffer], scs[:2])
    with pytest.raises(BatchInputError, match="one time grid"):
        simulate_batch(ops[:2], [scs[0], S.Scenario(scs[1].events, t_end=T_END, dt=0.005)])
    with pytest.raises(BatchInputError, match=r"scenarios\[1\] must be a Scenario"):
        simulate_batch(ops[:2], [scs[0], "fault"])

    class Other:
        input, output, Ts, u_min, u_max = "M2", "delta", 0.01, -0.1, 0.1

    with pytest.raises(UnsupportedBatchControllerError, match="lead-lag, PSS and neural controllers only"):
        simulate_batch(ops[:2], scs[:2], [Other(), None])
    assert issubclass(BatchInputError, ValueError) and issubclass(UnsupportedBatchControllerError,
                                                                  ValueError)
