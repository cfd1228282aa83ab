"""Tests of the adaptive neural damping controller and its pre-control phase.

The closed-loop tests are written against a :class:`PretrainProblem` (a plant
episode callable): each entry of ``PROBLEMS`` is a plant. Two are
:class:`ToyOscillator`, a negatively damped (ζ = -0.02) 1.5 Hz swing-equation
oscillator sampled at Ts = 0.01 s; one is the model linearised at the heavy
condition with the paper's best pair δ -> M2 (``model_problem``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from owpp_model.controllers import NeuralController, NeuralDampingController, NeuralIdentifier
from owpp_model.controllers.neural import difference_basis, identifier_regressors
from owpp_model.controllers.neural.fastpath import FastAdam, FastNet
from owpp_model.controllers.neural.networks import NeuralConfigError
from owpp_model.controllers.pretrain import (
    PretrainProblem,
    RecordingController,
    StaleWeightsError,
    cache_key,
    default_weights_path,
    itae,
    load_controller,
    load_weights,
    main,
    model_problem,
    plant_problem,
    pretrain,
    pretrain_key,
    pretrained_controller,
    record_episode,
    save_weights,
    train_identifier_offline,
)
from owpp_model.testing.toy_plant import ToyOscillator, toy_problem


@pytest.fixture(autouse=True)
def _cache_in_tmp(tmp_path, monkeypatch):
    """Weights written by a test go to its tmp_path, never the user's home."""
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path / "cache"))


PROBLEMS = [
    pytest.param(lambda: toy_problem(output="delta"), id="toy-delta->M2"),
    pytest.param(lambda: toy_problem(output="omega"), id="toy-omega->M2"),
    pytest.param(lambda: model_problem(output="delta", condition="heavy"),
                 id="linear-heavy-delta->M2"),
]

#: Episode indices never used by pretrain() with its defaults (it uses 0-8).
HELD_OUT = (101, 102, 103)


def _run_toy(ctrl, steps=300, pulse=0.3, output="delta"):
    plant = ToyOscillator(output=output)
    return plant.run(ctrl, t_end=steps * plant.Ts, pulse=pulse)


# --------------------------------------------------------------------------
# the fast path is the autograd computation
# --------------------------------------------------------------------------
@pytest.mark.parametrize("sizes", [(3, 3, 4), (2, 1, 6), (5, 4, 3)])
@pytest.mark.parametrize("residual", [True, False])
def test_fast_identifier_gradient_equals_autograd(sizes, residual):
    n, m, hidden = sizes
    rng = np.random.default_rng(0)
    for trial in range(5):
        ident = NeuralIdentifier(n, m, hidden, seed=trial, residual=residual)
        with torch.no_grad():  # weights away from the initial scale, as after training
            ident.W1.mul_(3.0)
            ident.W2.mul_(2.0)
            ident.b2.fill_(0.3)
        x = rng.normal(size=n + m) * 2.0
        target = float(rng.normal())
        fast = FastNet(ident)
        z, h = fast.forward(x)
        yhat = z + x[0] if residual else z
        fast.backward(x, h, yhat - target)

        xt = torch.from_numpy(x.copy())
        ident.zero_grad()
        loss = 0.5 * (ident(xt) - target) ** 2
        loss.backward()
        auto = torch.cat([p.grad.reshape(-1) for p in (ident.W1, ident.b1, ident.W2, ident.b2)])
        assert yhat == pytest.approx(ident(xt).item(), abs=1e-12)
        np.testing.assert_allclose(fast.grad, auto.numpy(), rtol=1e-10, atol=1e-12)
        assert np.abs(fast.grad).max() > 1e-3  # not a vacuous comparison


@pytest.mark.parametrize("effort", [0.0, 0.7])
def test_fast_controller_gradient_through_identifier_equals_autograd(effort):
    rng = np.random.default_rng(1)
    n, m, n_y, n_u = 3, 3, 3, 2
    for trial in range(5):
        ident = NeuralIdentifier(n, m, 4, seed=10 + trial)
        ctrl = NeuralController(n_y, n_u, 4, seed=20 + trial, out_init=1.0)
        with torch.no_grad():
            ident.W1.mul_(2.0)
            ctrl.W2.mul_(3.0)
        xco = rng.normal(size=n_y + n_u)
        xid = rng.normal(size=n + m)
        fid, fco = FastNet(ident), FastNet(ctrl)
        zc, hc = fco.forward(xco)
        z0, h0 = fco.rest()
        g, g0 = math.tanh(zc), math.tanh(z0)
        v = g - g0                                  # the output minus the output at rest
        xid[n] = v
        z, h = fid.forward(xid)
        yhat = z + xid[0]
        gain = fid.dz_dx(h, n)
        dv = yhat * gain + effort * v
        fco.backward(xco, hc, dv * (1.0 - g * g))
        fco.subtract_rest(h0, dv * (1.0 - g0 * g0))

        # autograd: controller -> identifier (weights frozen), cost ½ŷ² + ½ρv²
        xco_t = torch.from_numpy(xco.copy())
        vt = ctrl(xco_t)
        assert vt.item() == pytest.approx(v, abs=1e-14)
        xin = torch.from_numpy(xid.copy())
        x = torch.cat([xin[:n], vt.reshape(1), xin[n + 1:]])
        for p in ident.parameters():
            p.requires_grad_(False)
        cost = 0.5 * ident(x) ** 2 + 0.5 * effort * vt**2
        ctrl.zero_grad()
        cost.backward()
        auto = torch.cat([p.grad.reshape(-1) for p in (ctrl.W1, ctrl.b1, ctrl.W2, ctrl.b2)])
        assert all(p.grad is None for p in ident.parameters())
        np.testing.assert_allclose(fco.grad, auto.numpy(), rtol=1e-10, atol=1e-12)
        assert np.abs(fco.grad).max() > 1e-4

        # the sensitivity used for the gradient, against autograd's input gradient
        xg = torch.from_numpy(xid.copy()).requires_grad_(True)
        ident(xg).backward()
        assert gain == pytest.approx(xg.grad[n].item(), rel=1e-10, abs=1e-12)


def test_fast_adam_equals_torch_adam():
    ident = NeuralIdentifier(seed=4)
    ref = NeuralIdentifier(seed=4)
    fast = FastNet(ident)
    opt_f = FastAdam(fast, lr=0.01)
    opt_t = torch.optim.Adam(ref.parameters(), lr=0.01)
    rng = np.random.default_rng(2)
    for _ in range(50):
        g = rng.normal(size=fast.grad.size) * rng.uniform(1e-6, 1.0)
        fast.grad[:] = g
        opt_f.step()
        off = 0
        for p in ref.parameters():
            p.grad = torch.from_numpy(g[off:off + p.numel()].reshape(p.shape).copy())
            off += p.numel()
        opt_t.step()
    np.testing.assert_allclose(ident.flat_numpy(), ref.flat_numpy(), rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
@pytest.mark.parametrize("excitation", [0.0, 0.03])
@pytest.mark.parametrize("Td", [0.0, 0.02])
def test_numpy_backend_reproduces_autograd_backend_over_a_run(optimizer, excitation, Td):
    kw = dict(optimizer=optimizer, eta_id=0.05, eta_co=0.05, excitation=excitation, seed=3,
              effort=0.1, Td=Td)
    a = NeuralDampingController(backend="numpy", **kw)
    b = NeuralDampingController(backend="autograd", **kw)
    ra, rb = _run_toy(a, 300), _run_toy(b, 300)
    # SGD carries round-off (1e-16) through 300 steps almost unchanged. Adam
    # divides by sqrt(v): where a gradient is nearly zero its step is ~lr
    # whatever the gradient's size, so a 1e-16 difference in a 1e-9 gradient
    # becomes a 1e-7 relative difference in that step (both are exact to
    # round-off per call: test_fast_adam_equals_torch_adam).
    tol = 1e-10 if optimizer == "sgd" else 1e-6
    np.testing.assert_allclose(ra["u"], rb["u"], rtol=0, atol=tol)
    ha, hb = a.history, b.history
    for key in ("omega_hat", "e_co", "co_w_out", "id_w_out"):
        np.testing.assert_allclose(ha[key], hb[key], rtol=0, atol=tol * 10, equal_nan=True)
    np.testing.assert_allclose(a.identifier.flat_numpy(), b.identifier.flat_numpy(), atol=tol * 10)
    np.testing.assert_allclose(a.controller.flat_numpy(), b.controller.flat_numpy(), atol=tol * 10)
    assert np.abs(ra["u"]).max() > 1e-3  # the controller did act


def test_modules_are_the_source_of_the_weights():
    c = NeuralDampingController(eta_id=0.05, seed=0)
    before = {k: v.clone() for k, v in c.identifier.state_dict().items()}
    _run_toy(c, 100)
    after = c.identifier.state_dict()
    assert any(not torch.equal(before[k], after[k]) for k in before)
    # the fast views and the module parameters are the same memory
    assert c.identifier.shares_storage() and c.controller.shares_storage()
    np.testing.assert_array_equal(c._fid.W1, c.identifier.W1.detach().numpy())
    # the module evaluates to the prediction the controller uses
    xt = torch.from_numpy(c._xid.copy())
    assert c.identifier(xt).item() == pytest.approx(c._yhat, abs=1e-12)


def test_online_regressor_equals_offline_regressor():
    """The identifier sees online exactly the rows identifier_regressors builds."""
    ident = NeuralIdentifier(seed=5)
    c = NeuralDampingController(identifier=ident, adapt_identifier=False,
                                adapt_controller=False, act=False, excitation=0.08, seed=5)
    r = _run_toy(c, 400)
    h = c.history
    X, target = identifier_regressors(r["omega"], r["u"], n=3, m=3, omega_scale=c.omega_scale,
                                      u_max=c.u_max, basis=difference_basis(3, c.Ts, c.f_mode))
    with torch.no_grad():
        offline = ident(torch.from_numpy(X)).numpy() * c.omega_scale
    np.testing.assert_allclose(h["omega_hat"][1:], offline, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(target * c.omega_scale, r["omega"][1:], rtol=1e-12)
    assert np.abs(r["u"]).max() > 0.05


def test_difference_basis_is_invertible_and_differences_a_ramp():
    T = difference_basis(3, 0.01, 1.5)
    assert abs(np.linalg.det(T)) > 1e-6
    g = 1.0 / (2 * math.pi * 1.5 * 0.01)
    ramp = np.array([3.0, 2.0, 1.0])  # newest first
    np.testing.assert_allclose(T @ ramp, [3.0, g, g], atol=1e-12)
    np.testing.assert_allclose(T @ np.array([1.0, 0.0, 0.0]), [1.0, g, 0.0], atol=1e-12)
    np.testing.assert_array_equal(difference_basis(4, 0.01, features="raw"), np.eye(4))
    with pytest.raises(ValueError):
        difference_basis(3, 0.01, features="bogus")


# --------------------------------------------------------------------------
# the controller is a deviation: zero at rest whatever its weights
# --------------------------------------------------------------------------
def _biased(seed: int, **kw) -> NeuralDampingController:
    """A controller whose network alone is far from zero at zero input (large biases)."""
    c = NeuralDampingController(seed=seed, **kw)
    rng = np.random.default_rng(seed)
    with torch.no_grad():
        c.controller.b1.copy_(torch.from_numpy(rng.uniform(-1.5, 1.5, c.controller.hidden)))
        c.controller.W2.copy_(torch.from_numpy(rng.uniform(-2, 2, (1, c.controller.hidden))))
        c.controller.b2.fill_(0.8)
    c.adopt_weights()
    c.reset()
    return c


@pytest.mark.parametrize("backend", ["numpy", "autograd"])
@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
def test_the_output_at_rest_is_zero_whatever_the_weights(backend, optimizer):
    """At rest (y = 0, Δω = 0) every command is exactly 0 and the controller does not learn,
    though its network alone gives g(0) = tanh(w2 tanh(b1) + b2), far from 0."""
    for seed in range(4):
        c = _biased(seed, backend=backend, optimizer=optimizer, eta_co=0.5)
        with torch.no_grad():
            g0 = c.controller.rest_output().item()
        assert abs(g0) > 0.2                                   # the network's own offset
        with torch.no_grad():
            assert c.controller(torch.zeros(c.controller.n_in, dtype=torch.float64)).item() == 0.0
        before = c.controller.flat_numpy().copy()
        assert all(c.step(0.0, 0.0) == 0.0 for _ in range(300))
        np.testing.assert_array_equal(c.controller.flat_numpy(), before)   # zero gradient at rest


def test_the_rest_output_follows_the_weights_as_they_learn():
    """After online learning has changed every weight the output at rest is still 0:
    g(0) is recomputed from the present weights, not frozen at its start value."""
    c = _biased(1, eta_co=0.5, eta_id=0.05)
    with torch.no_grad():
        g_start = c.controller.rest_output().item()
        r = _run_toy(c, 300)
        g_now = c.controller.rest_output().item()
    assert np.abs(r["u"]).max() > 1e-3
    assert abs(g_now - g_start) > 1e-3                         # learning moved the offset
    c.adapt_identifier = c.adapt_controller = False            # the learnt weights, at rest:
    u = [c.step(0.0, 0.0) for _ in range(300)]                 # the past outputs die out
    assert max(abs(x) for x in u[-50:]) < 1e-12               # (a stale g(0): u_scale |Δg| > 1e-4)
    twin = NeuralDampingController(seed=1, weights=c.state_dict())   # these weights, empty history
    assert all(twin.step(0.0, 0.0) == 0.0 for _ in range(50))


# --------------------------------------------------------------------------
# protocol v2: the identifier learns from the applied input; asymmetric limits
# --------------------------------------------------------------------------
class _V1:
    """The controller seen through protocol v1 (no ``applied``)."""

    def __init__(self, c):
        self.c, self.input, self.output, self.Ts = c, c.input, c.output, c.Ts

    def reset(self):
        self.c.reset()

    def step(self, y, w):
        return self.c.step(y, w)


def test_identifier_regressor_holds_the_applied_not_the_commanded_input():
    ident = NeuralIdentifier(seed=5)
    c = NeuralDampingController(identifier=ident, adapt_identifier=False,
                                adapt_controller=False, act=False, excitation=0.08, seed=5)
    plant = ToyOscillator(u_limits=(-0.03, 0.02))  # the actuator follows only part of it
    r = plant.run(c, t_end=4.0, pulse=0.3)
    h = c.history
    clipped = r["u"] != r["u_cmd"]
    assert clipped.mean() > 0.3  # the limit really binds
    np.testing.assert_array_equal(h["u"], r["u_cmd"])
    np.testing.assert_array_equal(h["u_applied"], r["u"])
    basis = difference_basis(3, c.Ts, c.f_mode)

    def offline(u):
        X, _ = identifier_regressors(r["omega"], u, n=3, m=3, omega_scale=c.omega_scale,
                                     u_max=c.u_scale, basis=basis)
        with torch.no_grad():
            return ident(torch.from_numpy(X)).numpy() * c.omega_scale

    np.testing.assert_allclose(h["omega_hat"][1:], offline(r["u"]), rtol=1e-12, atol=1e-15)
    assert np.abs(h["omega_hat"][1:] - offline(r["u_cmd"])).max() > 1e-6


def test_applied_as_commanded_is_the_protocol_v1_run_bit_for_bit():
    kw = dict(seed=3, eta_id=0.05, excitation=0.02, optimizer="adam")
    a, b = NeuralDampingController(**kw), NeuralDampingController(**kw)
    _run_toy(a, 400)            # the toy plant calls applied(u) every sample
    _run_toy(_V1(b), 400)       # never called
    for key, va in a.history.items():
        np.testing.assert_array_equal(va, b.history[key])


@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
def test_backends_agree_when_the_actuator_clips(optimizer):
    kw = dict(optimizer=optimizer, eta_id=0.05, eta_co=0.05, excitation=0.03, seed=3)
    a = NeuralDampingController(backend="numpy", **kw)
    b = NeuralDampingController(backend="autograd", **kw)
    plant = ToyOscillator(u_limits=(-0.01, 0.015))
    ra, rb = plant.run(a, t_end=3.0), plant.run(b, t_end=3.0)
    assert np.mean(ra["u"] != ra["u_cmd"]) > 0.1
    tol = 1e-10 if optimizer == "sgd" else 1e-6
    np.testing.assert_allclose(ra["u_cmd"], rb["u_cmd"], rtol=0, atol=tol)
    np.testing.assert_allclose(a.history["omega_hat"], b.history["omega_hat"], rtol=0,
                               atol=tol * 10, equal_nan=True)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.005, 0.5), st.floats(0.005, 0.5), st.floats(0.0, 1.0),
       st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1.0, 1.0)), min_size=1, max_size=40))
def test_asymmetric_limits_bound_every_command(lo, hi, excitation, samples):
    c = NeuralDampingController(seed=2, u_min=-lo, u_max=hi, excitation=excitation,
                                eta_co=5.0)
    assert c.u_scale == max(lo, hi)
    for y, w in samples:
        u = c.step(y, w)
        assert math.isfinite(u) and -lo <= u <= hi
        c.applied(u)


def test_asymmetric_limits_are_reached_and_stored_with_the_weights(tmp_path):
    c = NeuralDampingController(seed=0, u_min=-0.02, u_max=0.1, excitation=0.5)
    r = _run_toy(c, 300)
    assert r["u"].min() == pytest.approx(-0.02) and r["u"].max() == pytest.approx(0.1)
    path = save_weights(tmp_path / "w.pt", c, key="a" * 64)
    loaded = load_controller(path, "a" * 64)
    assert (loaded.u_min, loaded.u_max) == (-0.02, 0.1)
    with pytest.raises(ValueError, match="u_min"):
        NeuralDampingController(seed=0).load_state_dict(c.state_dict())
    with pytest.raises(ValueError, match="u_min < 0 < u_max"):
        NeuralDampingController(u_min=0.01)


def test_applied_misuse_and_non_finite_applied_value():
    c = NeuralDampingController(seed=0)
    with pytest.raises(RuntimeError, match="before the first step"):
        c.applied(0.0)
    c.step(0.01, 1e-4)
    c.applied(float("nan"))
    assert c.status == "nan" and "applied" in c.fault_message and c.fault_step == 0
    assert c.step(0.01, 1e-4) == 0.0


# --------------------------------------------------------------------------
# identifier learning
# --------------------------------------------------------------------------
def _held_out_loss(ident, recs, c):
    basis = difference_basis(ident.n, c.Ts, c.f_mode)
    losses = []
    for r in recs:
        X, t = identifier_regressors(r.omega, r.u, n=ident.n, m=ident.m,
                                     omega_scale=c.omega_scale, u_max=c.u_max, basis=basis)
        keep = (np.abs(X).max(axis=1) <= 20) & (np.abs(t) <= 20)
        with torch.no_grad():
            pred = ident(torch.from_numpy(X[keep])).numpy()
        losses.append(0.5 * np.mean((pred - t[keep]) ** 2))
    return float(np.mean(losses))


@pytest.mark.parametrize("make_problem", PROBLEMS)
def test_identifier_error_on_held_out_data_falls_tenfold(make_problem):
    problem = make_problem()
    c = NeuralDampingController(problem.input, problem.output, problem.Ts, problem.u_max,
                                **problem.controller_defaults)
    train = [record_episode(problem, 0)] + [
        record_episode(problem, i, amplitude=problem.u_max, seed=i) for i in (1, 2)]
    held = [record_episode(problem, i, amplitude=problem.u_max, seed=i) for i in HELD_OUT]
    untrained = NeuralIdentifier(seed=0)
    before = _held_out_loss(untrained, held, c)
    fit = train_identifier_offline([r.omega for r in train], [r.u for r in train],
                                   Ts=problem.Ts, u_max=problem.u_max, f_mode=c.f_mode, seed=0)
    after = _held_out_loss(fit.identifier, held, c)
    assert after <= before / 10.0, (before, after)
    # and it has learnt dynamics, not just persistence Δω(k+1) = Δω(k)
    assert fit.best_val_loss < fit.persistence_val_loss / 10.0
    assert fit.train_loss[-1] < fit.train_loss[0] / 10.0


def test_identifier_learns_the_input_sensitivity():
    problem = toy_problem(output="delta")
    plant = ToyOscillator()
    recs = [record_episode(problem, i, amplitude=0.1, seed=i) for i in (1, 2)]
    fit = train_identifier_offline([r.omega for r in recs], [r.u for r in recs],
                                   Ts=0.01, u_max=0.1)
    c = NeuralDampingController(identifier=fit.identifier, adapt_identifier=False,
                                adapt_controller=False, act=False, excitation=0.1, seed=9)
    _run_toy(c, 500, pulse=0.15)
    gain = c.history["id_gain"][50:]
    true = plant.Bd[1, 0]  # ∂Δω(k+1)/∂u(k) of the exactly discretised plant, pu per pu
    assert np.median(gain) == pytest.approx(true, rel=0.1)


# --------------------------------------------------------------------------
# closed loop: the neural controller damps the oscillation
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def pretrained():
    cache: dict[str, object] = {}

    def get(make_problem, seed=0):
        problem = make_problem()
        key = (problem.output, problem.input, seed)
        if key not in cache:
            cache[key] = (problem, pretrain(problem, seed=seed))
        return cache[key]

    return get


def _closed_loop_itae(problem: PretrainProblem, controller, index: int) -> float:
    controller.reset()
    problem.episode(controller, index)
    assert controller.status == "ok", controller.fault_message
    return itae(controller.history["omega"], problem.Ts)


@pytest.mark.parametrize("make_problem", PROBLEMS)
def test_neural_controller_lowers_itae(make_problem, pretrained):
    problem, res = pretrained(make_problem)
    assert not res.controller_fit.faults
    for index in HELD_OUT:
        open_loop = itae(record_episode(problem, index).omega, problem.Ts)
        closed = _closed_loop_itae(problem, res.controller, index)
        assert closed < 0.2 * open_loop, (index, closed, open_loop)
        assert np.abs(res.controller.history["u"]).max() <= problem.u_max


def test_pretraining_beats_no_pretraining_and_records_curves(pretrained):
    problem, res = pretrained(PROBLEMS[0].values[0])
    fit = res.identifier_fit
    assert fit.train_loss.shape == fit.val_loss.shape == (1500,)
    assert fit.best_val_loss < fit.untrained_val_loss / 10
    assert res.controller_fit.cascade_itae.shape == (4,)
    assert np.all(np.isfinite(res.controller_fit.excite_e_id))
    assert len(res.key) == 64


# --------------------------------------------------------------------------
# reproducibility
# --------------------------------------------------------------------------
@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
def test_same_seed_identical_traces(optimizer):
    def run(seed):
        c = NeuralDampingController(seed=seed, optimizer=optimizer, eta_id=0.05,
                                    excitation=0.02)
        _run_toy(c, 500)
        return c

    a, b, other = run(7), run(7), run(8)
    ha, hb = a.history, b.history
    for key in ha:
        np.testing.assert_array_equal(ha[key], hb[key])
    assert not np.array_equal(ha["u"], other.history["u"])
    # reset returns to the same start: a rerun is identical too
    a_u = ha["u"].copy()
    _run_toy(a, 500)
    np.testing.assert_array_equal(a.history["u"], a_u)


def test_history_shapes_and_units():
    c = NeuralDampingController(seed=0)
    r = _run_toy(c, 250)
    h = c.history
    for key in ("t", "y", "omega", "u", "omega_hat", "e_id", "e_co", "id_gain", "in_range"):
        assert h[key].shape == (250,)
    assert h["id_w_out"].shape == h["co_w_out"].shape == (250, 4)
    np.testing.assert_allclose(h["t"], np.arange(250) * 0.01)
    np.testing.assert_array_equal(h["u"], r["u"])
    np.testing.assert_array_equal(h["omega"], r["omega"])
    np.testing.assert_array_equal(h["y"], r["delta"])
    assert math.isnan(h["e_id"][0]) and np.all(np.isfinite(h["e_id"][1:]))
    np.testing.assert_allclose(h["e_id"][1:], 0.5 * (h["omega"][1:] - h["omega_hat"][1:]) ** 2,
                               rtol=1e-9, atol=1e-20)


def test_history_grows_past_initial_capacity():
    c = NeuralDampingController(seed=0)
    _run_toy(c, 5000)
    h = c.history
    assert h["u"].shape == (5000,) and np.all(np.isfinite(h["u"]))
    np.testing.assert_allclose(h["t"][-1], 49.99)


# --------------------------------------------------------------------------
# guardrails
# --------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["eta_id", "eta_co"])
@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
def test_diverging_learning_rate_is_caught(which, optimizer):
    kw = {"eta_id": 0.005, "eta_co": 0.05, which: 1e8}
    c = NeuralDampingController(seed=0, optimizer=optimizer, **kw)
    r = _run_toy(c, 600)
    assert c.status in ("diverged", "nan")
    assert c.fault_message and str(c.fault_step) in c.fault_message
    assert c.fault_time == pytest.approx(c.fault_step * c.Ts)
    u = r["u"]
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= c.u_max)
    assert np.all(u[c.fault_step:] == 0.0)
    # the weights stopped changing at the fault
    w = c.controller.flat_numpy().copy()
    c.step(0.01, 1e-3)
    np.testing.assert_array_equal(c.controller.flat_numpy(), w)
    # reset clears the fault and restores the initial weights
    c.reset()
    assert c.status == "ok" and c.fault_message == "" and c.fault_step is None


def test_reasonable_learning_rate_does_not_trip_the_guardrail():
    c = NeuralDampingController(seed=0, eta_id=0.005, eta_co=0.05)
    _run_toy(c, 2000)
    assert c.status == "ok", c.fault_message


def test_non_finite_input_stops_adaptation():
    c = NeuralDampingController(seed=0)
    c.step(0.01, 1e-3)
    assert c.step(float("nan"), 1e-3) == 0.0
    assert c.status == "nan" and "non-finite input" in c.fault_message
    assert c.step(0.01, 1e-3) == 0.0
    assert c.fault_step == 1


def test_weight_bound_is_a_divergence():
    w0 = max(np.abs(NeuralIdentifier(seed=0).flat_numpy()).max(),
             np.abs(NeuralController(seed=1).flat_numpy()).max())
    c = NeuralDampingController(seed=0, eta_id=1.0, weight_bound=1.05 * w0)
    _run_toy(c, 300)
    assert c.status == "diverged" and "weight" in c.fault_message
    assert c.fault_step > 0
    c = NeuralDampingController(seed=0, weight_bound=0.9 * w0)
    assert c.step(0.0, 0.0) == 0.0 and c.status == "diverged" and c.fault_step == 0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e6, 1e6), st.floats(-1e3, 1e3)), min_size=1, max_size=60),
       st.floats(0.0, 1.0), st.sampled_from(["sgd", "adam"]))
def test_output_always_limited_and_finite(samples, excitation, optimizer):
    c = NeuralDampingController(seed=1, u_max=0.07, excitation=excitation, optimizer=optimizer,
                                eta_id=0.5, eta_co=5.0)
    for y, w in samples:
        u = c.step(y, w)
        assert math.isfinite(u) and abs(u) <= 0.07
    assert c.status in ("ok", "nan", "diverged")


# --------------------------------------------------------------------------
# weights: save, load, cache key
# --------------------------------------------------------------------------
def test_save_load_round_trip(tmp_path):
    c = NeuralDampingController(seed=3, eta_id=0.05)
    _run_toy(c, 300)
    key = cache_key({"plant": ToyOscillator().params(), "controller": c.config()})
    path = save_weights(tmp_path / "w.pt", c, key=key, params={"x": 1.0}, meta={"note": "t"})
    loaded = load_controller(path, key)
    assert loaded.config() == c.config() and loaded.options() == c.options()
    np.testing.assert_array_equal(loaded.identifier.flat_numpy(), c.identifier.flat_numpy())
    np.testing.assert_array_equal(loaded.controller.flat_numpy(), c.controller.flat_numpy())
    # the loaded weights are the reset state of the loaded controller, and of c after load
    c.load_state_dict(load_weights(path, key))
    _run_toy(c, 200)
    _run_toy(loaded, 200)
    np.testing.assert_array_equal(c.history["u"], loaded.history["u"])
    assert load_weights(path, key)["meta"] == {"note": "t"}


def test_stale_cache_key_is_refused(tmp_path):
    plant = ToyOscillator()
    c = NeuralDampingController(seed=0)
    params = {"plant": plant.params(), "controller": c.config()}
    key = cache_key(params)
    path = save_weights(tmp_path / "w.pt", c, key=key, params=params)
    changed = {"plant": {**plant.params(), "zeta": -0.03}, "controller": c.config()}
    new_key = cache_key(changed)
    assert new_key != key
    with pytest.raises(StaleWeightsError, match="plant.zeta: stored -0.02, now -0.03"):
        load_weights(path, new_key, expected_params=changed)
    with pytest.raises(StaleWeightsError, match="stale"):
        load_controller(path, new_key)
    assert issubclass(StaleWeightsError, ValueError)
    load_weights(path, key)  # the right key still loads


def test_load_state_dict_rejects_other_sizes():
    c = NeuralDampingController(seed=0, n_y=4)
    with pytest.raises(ValueError, match="n_y"):
        NeuralDampingController(seed=0).load_state_dict(c.state_dict())


def test_cache_key_covers_everything():
    @dataclasses.dataclass
    class P:
        Xd: float = 1.0
        M: float = 12.0

    base = {"params": P(), "cond": {"Pw": 0.9, "Qw": 0.1}, "Ts": 0.01, "seed": 0,
            "sizes": (3, 3, 4), "opts": {"hvdc": True, "frame": "machine"}}
    k = cache_key(base)
    assert k == cache_key(dict(reversed(list(base.items()))))  # order-free
    variants = [
        {**base, "params": P(M=12.000000001)},
        {**base, "cond": {"Pw": 0.9, "Qw": 0.2}},
        {**base, "Ts": 0.005},
        {**base, "seed": 1},
        {**base, "sizes": (3, 3, 5)},
        {**base, "opts": {"hvdc": False, "frame": "machine"}},
        {**base, "extra": np.array([1.0, 2.0])},
    ]
    keys = {cache_key(v) for v in variants}
    assert len(keys) == len(variants) and k not in keys
    assert cache_key({"a": 1}) != cache_key({"a": 1.0})
    with pytest.raises(TypeError):
        cache_key({"f": object()})


# --------------------------------------------------------------------------
# protocol helpers and the command line
# --------------------------------------------------------------------------
def test_recording_controller_records_what_it_applies():
    rec = RecordingController("M2", "delta", 0.01, 0.1, amplitude=0.5, hold=4, seed=0)
    for k in range(20):
        u = rec.step(0.1 * k, 1e-4 * k)
        assert abs(u) <= 0.1
    r = rec.recording()
    assert r.u.shape == (20,) and np.all(r.u[0:4] == r.u[0])
    np.testing.assert_allclose(r.y, 0.1 * np.arange(20))
    rec.applied(0.0125)  # protocol v2: the record holds what reached the actuator
    assert rec.recording().u[-1] == 0.0125 and rec.recording().u.shape == (20,)


def test_invalid_arguments():
    with pytest.raises(ValueError):
        NeuralDampingController(optimizer="rmsprop")
    with pytest.raises(ValueError):
        NeuralDampingController(backend="jax")
    with pytest.raises(ValueError, match="y_scale"):
        NeuralDampingController(output="something")
    with pytest.raises(ValueError):
        ToyOscillator(output="Vt")


def test_main_pretrains_and_writes_a_loadable_cache(tmp_path, capsys):
    out = tmp_path / "toy.pt"
    assert main(["--plant", "toy", "--out", str(out), "--n-cascade", "2"]) == 0
    text = capsys.readouterr().out
    key = text.split("key ")[1].split()[0]
    c = load_controller(out, key)
    assert c.output == "delta" and c.input == "M2"
    problem = toy_problem(output="delta")
    open_loop = itae(record_episode(problem, HELD_OUT[0]).omega, problem.Ts)
    assert _closed_loop_itae(problem, c, HELD_OUT[0]) < 0.2 * open_loop
    with pytest.raises(StaleWeightsError):
        load_controller(out, "0" * 64)


def test_main_rejects_an_unknown_plant(capsys):
    assert main(["--plant", "nonsense"]) == 2           # a usage error, one line, no traceback
    err = capsys.readouterr().err
    assert "--plant" in err and "Traceback" not in err


# --------------------------------------------------------------------------
# the real model
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def heavy():
    import owpp_model as om

    params = om.SystemParams()
    return params, om.solve_operating_point(params, om.HEAVY)


def test_pretrained_controller_on_the_model_caches_and_damps(heavy, tmp_path_factory):
    import dataclasses as dc

    import owpp_model as om
    from owpp_model.simulation import scenarios as S

    params, op = heavy
    cache = tmp_path_factory.mktemp("weights")
    kw = dict(output="delta", input="M2", cache_dir=cache, shipped=False)
    c = pretrained_controller(params, op, **kw)
    assert c.Td == 0.02 and c.config()["Td"] == 0.02    # δ is measured away from M2
    files = list(cache.glob("neural_*.pt"))
    assert len(files) == 1
    # a second call loads the same weights from the cache instead of retraining
    c2 = pretrained_controller(params, op, **kw)
    np.testing.assert_array_equal(c.identifier.flat_numpy(), c2.identifier.flat_numpy())
    np.testing.assert_array_equal(c.controller.flat_numpy(), c2.controller.flat_numpy())
    assert list(cache.glob("neural_*.pt")) == files
    # the file is named by the key of this plant (the CLI's `--plant model` key too)
    key, _ = pretrain_key(plant_problem(params, op, output="delta"))
    assert key == pretrain_key(model_problem(output="delta", condition="heavy"))[0]
    assert default_weights_path(key, cache) == files[0]
    # a changed parameter, condition or pair changes the key: stale weights are not reused
    other = dc.replace(params, KA=120.0)
    op2 = om.solve_operating_point(other, om.HEAVY)
    assert pretrain_key(plant_problem(other, op2, output="delta"))[0] != key
    assert pretrain_key(model_problem(output="delta", condition="light"))[0] != key
    assert pretrain_key(plant_problem(params, op, output="Vt"))[0] != key
    assert pretrain_key(plant_problem(params, op, output="delta"), seed=1)[0] != key
    assert pretrain_key(plant_problem(params, op, output="delta", Td=0.0))[0] != key
    assert pretrain_key(plant_problem(params, op, output="delta", Td=0.02))[0] == key

    lin = om.linearize(op)
    for sc in (S.paper_linear(), S.step_Pm(0.05, 20.0)):
        none = om.simulate_linear(lin, sc)
        res = om.simulate_linear(lin, sc, c)
        assert res.status == "ok" and c.status == "ok", c.fault_message
        assert itae(res.y["omega"], c.Ts) < 0.5 * itae(none.y["omega"], c.Ts)
        assert np.abs(res.u).max() <= c.u_max


def test_neural_controller_keeps_synchronism_in_the_nonlinear_heavy_fault(heavy):
    import owpp_model as om
    from owpp_model.simulation import scenarios as S

    params, op = heavy
    problem = model_problem(output="delta", condition="heavy")
    c = pretrain(problem, seed=0).controller
    sc = S.paper_nonlinear_heavy()
    assert om.simulate(op, sc).status == "pole_slip"  # what it is up against
    res = om.simulate(op, sc, c)
    assert res.status == "ok" and c.status == "ok", (res.message, c.fault_message)
    assert np.abs(res.u).max() <= c.u_max
    # the simulator reports what reached the converter (M2 <= M_max clips from above),
    # and the identifier learnt from that
    h = c.history
    assert np.all(h["u_applied"] <= h["u"] + 1e-12)
    assert np.mean(h["u_applied"] < h["u"] - 1e-6) > 0.05


def test_pretraining_with_asymmetric_limits_keys_and_respects_them():
    problem = toy_problem(output="delta")
    kw = dict(seed=0, n_cascade=1, identifier_epochs=200)
    res = pretrain(problem, u_min=-0.03, **kw)
    assert (res.controller.u_min, res.controller.u_max, res.controller.u_scale) == (-0.03, 0.1, 0.1)
    assert res.key == pretrain_key(problem, u_min=-0.03, **kw)[0]
    assert res.key != pretrain_key(problem, **kw)[0]
    assert res.key_params["controller"]["u_min"] == -0.03
    res.controller.reset()
    problem.episode(res.controller, HELD_OUT[0])
    u = res.controller.history["u"]
    assert u.min() >= -0.03 and u.max() <= 0.1


# --------------------------------------------------------------------------
# the measurement delay Td
# --------------------------------------------------------------------------
def test_the_delay_is_validated_and_is_part_of_the_configuration():
    from owpp_model.controllers.sampled_loop import DelayError

    for bad in (0.015, -0.01, math.nan):
        with pytest.raises(DelayError, match="Td"):
            NeuralDampingController(Td=bad)
    local = NeuralDampingController()
    remote = NeuralDampingController(Td=0.03)
    assert remote.n_delay == 3 and local.n_delay == 0
    assert "Td" not in local.config() and remote.config()["Td"] == 0.03   # 0: the old config
    with pytest.raises(NeuralConfigError, match="Td: stored 0.03"):       # weights fix the delay
        NeuralDampingController(weights=remote.state_dict())
    from owpp_model.controllers.pretrain import controller_from_state

    assert controller_from_state(remote.state_dict()).Td == 0.03


def test_the_default_delay_is_that_of_the_pair(heavy):
    params, op = heavy
    assert plant_problem(params, op, output="delta").controller_defaults["Td"] == 0.02
    assert plant_problem(params, op, output="Vm").controller_defaults["Td"] == 0.0  # at the PCC
    assert plant_problem(params, op, output="omega", input="Upss").controller_defaults["Td"] == 0.0
    assert plant_problem(params, op, output="delta", Td=0.05).controller_defaults["Td"] == 0.05


def test_the_learning_pairs_each_measurement_with_the_input_of_its_time_stamp():
    """With n samples of delay the identifier's regressor holds the inputs applied n samples
    before: the one-step prediction of the received Δω(k-n+1) depends on them, not on u(k)."""
    c = NeuralDampingController(Td=0.03, excitation=0.05, seed=2)
    plant = ToyOscillator(u_limits=(-0.02, 0.02))      # the clip: applied differs from commanded
    plant.run(c, t_end=1.0)
    h = c.history
    n, m = c.n, c.m
    a = h["u_applied"] / c.u_scale
    assert np.mean(h["u_applied"] != h["u"]) > 0.1
    k = h["t"].size - 1
    want = [a[k - 3 - i] for i in range(m)]           # a(k-3), a(k-4), a(k-5)
    np.testing.assert_array_equal(c._xid[n:], want)
    # the received Δω is the plant's 3 samples late
    free = ToyOscillator(u_limits=(-0.02, 0.02))
    c.reset()
    r = free.run(c, t_end=1.0)
    np.testing.assert_array_equal(c.history["omega"][3:], r["omega"][:-3])


def _median_gain(Td: float) -> tuple[float, float]:
    """Median identifier sensitivity |∂Δω̂/∂u| after pre-training on the toy plant with the
    delay Td, and the closed-loop ITAE over the open loop's on a held-out episode."""
    problem = toy_problem(output="delta")
    c = pretrain(problem, n_cascade=2, identifier_epochs=400, Td=Td).controller
    ratio = _closed_loop_itae(problem, c, HELD_OUT[0]) / itae(
        record_episode(problem, HELD_OUT[0], Td=Td).omega, problem.Ts)
    return float(np.nanmedian(np.abs(c.history["id_gain"]))), ratio


def test_a_delayed_controller_still_learns_the_effect_of_its_input():
    """The paper's one-step identifier, fed Δω(k-n) with u(k), would learn that u(k) has no
    effect on the next received sample (true for n >= 1) and give the controller no
    gradient; paired by time stamp it learns the same sensitivity as without delay."""
    g0, r0 = _median_gain(0.0)
    g2, r2 = _median_gain(0.02)
    print(f"median |dΔω̂/du|: {g0:.3g} (no delay), {g2:.3g} (20 ms); ITAE / open loop "
          f"{r0:.3f}, {r2:.3f}")
    assert 0.5 < g2 / g0 < 2.0
    assert r2 < 0.5
