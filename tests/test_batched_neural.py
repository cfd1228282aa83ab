"""The batched neural controller (issue 14, item 2): every batched run equals its single run.

One batch of thirteen runs: the pre-trained δ→M2 controllers of the light and
the heavy point (shipped weights, with their default 20 ms measurement delay),
faults at both locations and steps, other seeds with exploration, Adam, a
warm-up, an identification-only run, a guardrail that stops adaptation, the
actuator limit clipping, a pole slip that leaves the batch, other structures
and Ts (their own groups), other pairs, a lead-lag and no controller in the
same batch, and a 30 ms delay (its own group). Each run's traces and learning traces
(``SimResult.learning``) are compared with ``owpp_model.simulate`` of that run
(max abs difference <= 1e-8; they are equal bit for bit on this machine).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.controllers import NeuralDampingController
from owpp_model.controllers.neural.batched import NeuralBatch, NeuralBatchError
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.batched import simulate_batch
from owpp_model.simulation.batched_controllers import UnsupportedBatchControllerError

TOL = 1e-8
T_END = 10.0
P0 = om.SystemParams()


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """(ops, scenarios, controllers, batch result, weights before the batch)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("OWPP_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        heavy, light = (om.solve_operating_point(P0, c) for c in (om.HEAVY, om.LIGHT))
        heavy2 = om.solve_operating_point(P0, dataclasses.replace(om.HEAVY, Pw=1.15, Qw=0.35))
        nh = om.pretrained_controller(P0, heavy, save=False)
        nl = om.pretrained_controller(P0, light, save=False)
    wh = dict(weights=nh.state_dict(), f_mode=nh.f_mode, Td=nh.Td)   # the weights fix Td
    ll = om.design_lead_lag(om.linearize(heavy), "M2", "delta")
    F, St = om.Fault, om.Step
    cases = [   # (op, events, controller)
        (heavy, (St(0.0, "Pm", 0.05), F(4.0, "infinite_bus", 7.0)), nh),           # clips at M_max
        (light, (F(1.0, "pcc", 5.0),), nl),
        (heavy2, (St(0.5, "Pm", 0.03),), NeuralDampingController(seed=3, excitation=0.02, **wh)),
        (heavy, (F(2.003, "infinite_bus", 6.3),), NeuralDampingController(optimizer="adam", **wh)),
        (heavy, (F(2.0, "infinite_bus", 6.0),),                          # the guardrail stops it
         NeuralDampingController(eta_id=5.0, eta_co=50.0, **wh)),
        (light, (F(1.0, "infinite_bus", 40.0),), nl),                     # pole slip: leaves the batch
        (heavy2, (F(1.5, "pcc", 5.0), St(3.005, "M2", 0.01)),
         NeuralDampingController(seed=5, warmup=30, u_min=-0.05, excitation=0.01, f_mode=1.2)),
        (light, (St(0.2, "Pm", 0.05),),
         NeuralDampingController(seed=6, act=False, excitation=0.03, adapt_controller=False)),
        (heavy, (F(1.0, "pcc", 4.0),), NeuralDampingController(seed=7, hidden=3, n_u=0, Ts=0.02)),
        (heavy, (F(1.0, "infinite_bus", 5.0),),
         NeuralDampingController("M1", "Vt", seed=8, optimizer="adam", u_max=0.05)),
        (heavy2, (St(0.0, "Pm", 0.05), F(4.0, "infinite_bus", 7.0)), ll),
        (light, (F(1.0, "pcc", 5.0),), None),
        (heavy2, (F(1.0, "infinite_bus", 6.0),),                          # 3 samples late
         NeuralDampingController(seed=9, excitation=0.01, warmup=5, Td=0.03)),
    ]
    ops = [c[0] for c in cases]
    scs = [S.Scenario(c[1], t_end=T_END, name=f"case{k}") for k, c in enumerate(cases)]
    ctrls = [c[2] for c in cases]
    for c in ctrls:
        if isinstance(c, NeuralDampingController):
            c.reset()
    before = [(c.identifier.flat_numpy().copy(), c.controller.flat_numpy().copy())
              if isinstance(c, NeuralDampingController) else None for c in ctrls]
    res = simulate_batch(ops, scs, ctrls)
    return ops, scs, ctrls, res, before


def _maxdiff(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| over the finite entries; inf where the NaN patterns or shapes differ."""
    if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
        return math.inf
    differ = ~np.isnan(a) & (a != b)           # equal entries (inf too) differ by 0
    return float(np.max(np.abs(a[differ] - b[differ]), initial=0.0))


def test_the_batch_leaves_the_controllers_it_was_given_untouched(case):
    _, _, ctrls, _, before = case
    for c, w in zip(ctrls, before, strict=True):
        if w is not None:
            assert np.array_equal(c.identifier.flat_numpy(), w[0])
            assert np.array_equal(c.controller.flat_numpy(), w[1])
            assert c.history["t"].size == 0 and c.status == "ok"


def test_every_batched_run_and_its_learning_equal_the_single_run(case):
    ops, scs, ctrls, res, _ = case
    worst, worst_learning = 0.0, 0.0
    for k, (op, sc, c) in enumerate(zip(ops, scs, ctrls, strict=True)):
        one, got = om.simulate(op, sc, c), res.run(k)
        assert (got.status, got.message) == (one.status, one.message), k
        assert got.y.keys() == one.y.keys()
        d = max([_maxdiff(got.t, one.t)] + [_maxdiff(got.y[n], one.y[n]) for n in one.y])
        print(f"run {k} ({one.controller}, {one.status}): max |batch - single| over every trace {d:.1e}")
        assert d <= TOL, k
        worst = max(worst, d)
        assert got.metrics.keys() == one.metrics.keys()
        for key, v in one.metrics.items():
            assert _maxdiff(np.array([got.metrics[key]]), np.array([v])) <= TOL, (k, key)
        if one.learning is None:
            assert got.learning is None and not isinstance(c, NeuralDampingController)
            continue
        a, b = got.learning, one.learning
        assert (a.status, a.message, a.fault_step) == (b.status, b.message, b.fault_step), k
        assert a.history.keys() == b.history.keys()
        dl = max(_maxdiff(a.history[n], b.history[n]) for n in b.history)
        print(f"run {k}: max |batch - single| over the learning traces {dl:.1e} "
              f"({b.history['t'].size} samples, controller {b.status})")
        assert dl <= TOL, k
        worst_learning = max(worst_learning, dl)
    print(f"worst: traces {worst:.1e}, learning traces {worst_learning:.1e}")


def test_the_batch_covers_what_it_claims(case):
    _, _, ctrls, res, _ = case
    ln = res.learning
    assert res.status[5] == "pole_slip" and res.n_samples[5] < res.n_samples[1]   # left the batch
    assert ln[5].history["t"].size < ln[1].history["t"].size
    assert ln[4].status == "diverged" and ln[4].fault_step > 0          # the guardrail, mid-run
    assert np.all(ln[4].history["u"][ln[4].fault_step:] == 0.0)
    others = [k for k, c in enumerate(ctrls) if isinstance(c, NeuralDampingController) and k != 4]
    assert all(ln[k].status == "ok" for k in others)                      # it stopped alone
    h0 = ln[0].history                                                    # the actuator limit acts
    assert np.mean(h0["u_applied"] < h0["u"] - 1e-6) > 0.02
    assert ln[8].history["t"].size == round(T_END / 0.02)              # Ts = 2 dt: its own group
    assert ln[3].history["co_w_out"].shape[1] == 4 and ln[8].history["co_w_out"].shape[1] == 3
    assert np.any(ln[6].history["u"][:30] != 0.0) and np.all(ln[6].history["in_range"][:30] == 1.0)
    assert ln[10] is None and ln[11] is None
    # the delays: the pre-trained δ→M2 controllers' default 20 ms, none for the untrained
    # ones, 30 ms for the last; what the learning saw is the measurement that many samples late
    assert ctrls[0].Td == ctrls[1].Td == ctrls[2].Td == 0.02 and ctrls[6].Td == 0.0
    run = res.run(12)
    k = np.rint(run.t / 0.01).astype(int)
    at = {kk: i for i, kk in enumerate(k)}
    w = ln[12].history["omega"]
    assert ln[12].status == "ok" and np.all(w[:3] == 0.0)
    late = np.array([run.y["omega"][at[j - 3]] for j in range(3, w.size)])
    np.testing.assert_array_equal(w[3:], late)
    assert np.abs(w).max() > 1e-3


def test_same_seeds_give_the_same_exploration_and_other_seeds_do_not(case):
    ops, scs, _, _, _ = case
    kw = dict(excitation=0.03, act=False)
    ctrls = [NeuralDampingController(seed=s, **kw) for s in (1, 1, 2)]
    res = simulate_batch([ops[0]] * 3, [scs[2]] * 3, ctrls, metrics=False)
    u = [res.learning[k].history["u"] for k in range(3)]
    assert np.array_equal(u[0], u[1]) and not np.array_equal(u[0], u[2])
    assert np.abs(u[0]).max() > 0.5 * 0.03


def test_neural_batches_refuse_what_they_cannot_step(case):
    ops, scs, _, _, _ = case
    auto = NeuralDampingController()
    auto.backend = "autograd"          # (constructing one imports torch.optim: seconds)
    with pytest.raises(UnsupportedBatchControllerError, match=r"controllers\[1\].*backend 'autograd'"):
        simulate_batch(ops[:2], scs[:2], [None, auto])
    with pytest.raises(NeuralBatchError, match="must share n, m, n_y, n_u"):
        NeuralBatch([NeuralDampingController(), NeuralDampingController(hidden=3)])
    with pytest.raises(NeuralBatchError, match="at least one"):
        NeuralBatch([])
    odd = NeuralDampingController()
    odd.optimizer = "rmsprop"
    with pytest.raises(NeuralBatchError, match="'sgd' and 'adam'"):
        NeuralBatch([odd])
    assert issubclass(NeuralBatchError, ValueError)


def test_the_single_run_reports_what_its_controller_learnt(case):
    ops, scs, ctrls, _, _ = case
    c = ctrls[2]
    one = om.simulate(ops[2], scs[2], c)
    assert one.learning.history.keys() == c.history.keys()
    assert all(np.array_equal(one.learning.history[k], c.history[k], equal_nan=True)
               for k in c.history)
    assert one.learning.status == c.status and om.simulate(ops[2], scs[2]).learning is None


def test_without_learning_traces_the_runs_are_the_same(case):
    ops, scs, ctrls, res, _ = case
    idx = [0, 4, 8, 10]
    bare = simulate_batch([ops[k] for k in idx], [scs[k] for k in idx], [ctrls[k] for k in idx],
                          metrics=False, learning=False)
    for j, k in enumerate(idx):
        assert all(np.array_equal(bare.run(j).y[n], res.run(k).y[n], equal_nan=True) for n in res.y)
    assert bare.learning[0].history == {} and bare.learning[3] is None
    assert bare.learning[1].status == "diverged" and bare.learning[1].message == res.learning[4].message
