"""The fifth small-signal controller, ``neural_frozen``: the batched map against a per-cell loop
built by hand, the linearisation against finite differences of the network, the predicted EM
decay against simulations with the frozen controller, the limits, the wiring, and the numbers
that docs/atlas.md states about it."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from doc_tables import marked_table
from scipy.linalg import expm
from scipy.signal import cont2discrete, find_peaks

import owpp_model as om
from owpp_model import atlas
from owpp_model.atlas.loop import loop_modes, plant_pairs
from owpp_model.atlas.neural_frozen import frozen_loop_modes, frozen_neural
from owpp_model.controllers.neural import NeuralDampingController
from owpp_model.controllers.neural.features import difference_basis
from owpp_model.controllers.pretrain import pretrained_controller
from owpp_model.controllers.sampled_loop import expm_stack
from owpp_model.study import StudyArgumentError, StudySpec

P = om.SystemParams()
O = om.ModelOptions()
DOC = Path(__file__).resolve().parents[1] / "docs" / "atlas.md"


def _doc() -> str:
    """docs/atlas.md with its lines joined (a sentence may wrap) and − as -."""
    return " ".join(DOC.read_text(encoding="utf-8").split()).replace("−", "-")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """The per-user cache in a temporary directory (the shipped weights are only read)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("OWPP_CACHE_DIR", str(tmp_path_factory.mktemp("owpp_cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def heavy_map(cache):
    """A 6 x 5 Pw x P grid around the heavy Table 1 point, all five controllers."""
    grid = atlas.AtlasGrid("Pw", np.array([0.4, 0.6, 0.9, 1.2, 1.35, 1.5]), "P",
                           np.array([0.1, 0.2, 0.3, 0.4, 0.5]), om.HEAVY)
    design = atlas.design_controllers(P, om.HEAVY, O, neural=True)
    states = atlas.solve_cells(P, O, grid.conditions())
    return grid, design, states, atlas.small_signal_map(P, O, states, design, atlas.KNOWN_CONTROLLERS)


def _raw_loop(cond: om.OperatingConditions, fz: atlas.FrozenNeural) -> np.ndarray:
    """One cell's sampled loop on the raw sample histories, written out directly.

    State order [x, v(k-1), v(k-2), y(k-1), ..., y(k-L)] (not the library's, which realises
    the filter minimally), L = n_d + 2 for the controller's three samples of δ received
    n_d = Td / Ts samples late, the plant discretised by scipy.signal.cont2discrete.
    """
    lin = om.linearize(om.solve_operating_point(P, cond, O))
    b = lin.B[:, [lin.input_index("M2")]]
    c = lin.C[[lin.output_index("delta")], :]
    Phi, Gam, *_ = cont2discrete((lin.A, b, c, np.zeros((1, 1))), fz.Ts, method="zoh")
    n, us, nd = lin.A.shape[0], fz.u_scale, fz.n_delay
    a, bb = fz.a, fz.b
    L = nd + a.size - 1
    size = n + 2 + L
    M = np.zeros((size, size))
    # v(k) = a0 y(k-nd) + a1 y(k-nd-1) + a2 y(k-nd-2) + b0 v(k-1) + b1 v(k-2), y(k) = c x(k)
    rv = np.zeros(size)
    rv[n:n + 2] = bb
    for j, aj in enumerate(a):
        if nd + j == 0:
            rv[:n] += aj * c[0]
        else:
            rv[n + 1 + nd + j] += aj                # y(k - i) sits at column n + 1 + i
    M[:n, :n] = Phi
    M[:n] += us * Gam @ rv[None, :]
    M[n] = rv                                   # v(k)
    M[n + 1, n] = 1.0                           # v(k-1)
    M[n + 2, :n] = c[0]                         # y(k)
    for i in range(1, L):
        M[n + 2 + i, n + 1 + i] = 1.0           # y(k-i)
    return M


def _by_hand(cond: om.OperatingConditions, fz: atlas.FrozenNeural) -> tuple[float, complex]:
    """ζ_min and the EM eigenvalue of one cell's sampled loop (:func:`_raw_loop`)."""
    M = _raw_loop(cond, fz)
    z, V = np.linalg.eig(M)
    W = np.linalg.inv(V)
    part = np.abs(V * W.T)
    part /= part.sum(axis=1, keepdims=True)
    s = np.log(z.astype(complex)) / fz.Ts
    score = np.where(s.imag >= -1e-9, part[0] + part[1], -np.inf)
    zeta = -s.real / np.abs(s)
    return float(zeta.min()), complex(s[np.argmax(score)])


def test_batched_map_equals_the_loop_built_by_hand(heavy_map) -> None:
    grid, design, states, m = heavy_map
    i = m.controllers.index("neural_frozen")
    cells = np.flatnonzero(states.ok)[[0, 5, 11, -1]]
    for k, cond in zip(cells, grid.conditions(cells), strict=True):
        zmin, em = _by_hand(cond, design.neural)
        assert abs(m.zeta_min[i, k] - zmin) <= 1e-9, k
        assert abs(m.em[i, k] - em) <= 1e-9 * abs(em), k
    assert np.isnan(m.zeta_min[i, ~states.ok]).all()


def test_the_raw_history_loop_is_defective_and_the_minimal_one_is_not(cache) -> None:
    """docs/atlas.md: the raw-history realisation adds two states at z = 0 in a numerically
    defective Jordan block (no participation factors, no EM mode); the library's does not."""
    from owpp_model.analysis.eigen import eigen

    design = atlas.design_controllers(P, om.LIGHT, O, neural=True)
    raw = _raw_loop(om.LIGHT, design.neural)
    states = atlas.solve_cells(P, O, [om.LIGHT])
    pp = plant_pairs(P, O, states.x0, states.u0, [("M2", "delta")])
    minimal = frozen_loop_modes(pp.A, *pp.pairs[("M2", "delta")], design.neural)
    assert eigen(raw[None]).defective[0]
    assert raw.shape[0] == minimal.eigenvalues.shape[1] + 2
    z = np.linalg.eigvals(raw)
    assert np.sum(np.abs(z) < 1e-6) == 2 and not np.any(np.abs(np.exp(
        minimal.eigenvalues[0] * design.neural.Ts)) < 1e-6)
    assert np.isfinite(minimal.em[0])


def test_the_stacked_exponential_equals_scipy(heavy_map) -> None:
    _, design, states, _ = heavy_map
    idx = np.flatnonzero(states.ok)
    pp = plant_pairs(P, O, states.x0[idx], states.u0[idx], [("M2", "delta")])
    b = pp.pairs[("M2", "delta")][0]
    M = np.zeros((idx.size, 6, 6))
    M[:, :5, :5], M[:, :5, 5:] = pp.A * 0.01, b * 0.01
    want = np.stack([expm(x) for x in M])
    np.testing.assert_allclose(expm_stack(M), want, rtol=1e-12, atol=1e-14)
    big = M * 40                                   # 0.4 s steps: several squarings
    got, want = expm_stack(big), np.stack([expm(x) for x in big])
    err = np.abs(got - want).max(axis=(1, 2)) / np.abs(want).max(axis=(1, 2))
    assert err.max() <= 2e-12                      # relative to each matrix size (squarings)


def _step_map(ctrl: NeuralDampingController, y: np.ndarray, v_past: np.ndarray) -> float:
    """The controller's output v(k) from the raw samples y(k), y(k-1), ... and its past outputs."""
    Ty = difference_basis(ctrl.controller.n_y, ctrl.Ts, ctrl.f_mode, ctrl.y_features)
    x = np.concatenate([Ty @ y / ctrl.y_scale, v_past])
    with torch.no_grad():
        return float(ctrl.controller(torch.from_numpy(x)))


@pytest.mark.parametrize("cond", [om.HEAVY, om.LIGHT], ids=["heavy", "light"])
def test_the_linearisation_is_the_network_s_jacobian_at_rest(cache, cond) -> None:
    ctrl = pretrained_controller(P, om.solve_operating_point(P, cond), save=False)
    ctrl.adapt_identifier = ctrl.adapt_controller = False   # (the call's own flags are not kept)
    fz = frozen_neural(ctrl)
    ny, nu = ctrl.controller.n_y, ctrl.controller.n_u
    y0, v0 = np.zeros(ny), np.zeros(nu)
    assert _step_map(ctrl, y0, v0) == 0.0                   # zero at rest, exactly
    assert abs(fz.g_rest) > 0.01                             # though the network itself is not
    h = 1e-6
    for j in range(ny):
        e = np.zeros(ny)
        e[j] = h
        fd = (_step_map(ctrl, y0 + e, v0) - _step_map(ctrl, y0 - e, v0)) / (2 * h)
        assert fd == pytest.approx(fz.a[j], rel=1e-7, abs=1e-9), j
    for j in range(nu):
        e = np.zeros(nu)
        e[j] = h
        fd = (_step_map(ctrl, y0, v0 + e) - _step_map(ctrl, y0, v0 - e)) / (2 * h)
        assert fd == pytest.approx(fz.b[j], rel=1e-7, abs=1e-9), j
    # through the controller's own step(): at rest it commands nothing, and a small y(k)
    # moves the command by u_scale a0 y
    ctrl.reset()
    assert all(ctrl.step(0.0, 0.0) == 0.0 for _ in range(400))
    twin = copy.deepcopy(ctrl)
    du = (twin.step(1e-6, 0.0) - ctrl.step(-1e-6, 0.0)) / 2e-6
    assert du == pytest.approx(fz.u_scale * fz.a[0], rel=1e-6)


def _decay_rate(t: np.ndarray, w: np.ndarray, t0: float) -> float:
    """Slope (1/s) of ln|Δω| through the peaks of |Δω| after t0."""
    m = t >= t0
    a, tt = np.abs(w[m]), t[m]                    # Δω returns to 0 (the bus holds the speed)
    pk, _ = find_peaks(a)
    assert pk.size >= 8
    return float(np.polyfit(tt[pk], np.log(a[pk]), 1)[0])


@pytest.mark.parametrize("cond", [om.HEAVY, om.LIGHT], ids=["heavy", "light"])
def test_the_em_mode_predicts_the_decay_of_a_frozen_simulation(cache, cond) -> None:
    """A tiny Pm pulse (1e-3 pu for 0.1 s), the pre-trained controller with learning off."""
    design = atlas.design_controllers(P, cond, O, neural=True)
    states = atlas.solve_cells(P, O, [cond])
    m = atlas.small_signal_map(P, O, states, design, ("none", "neural_frozen"))
    sigma, sigma_open = float(m.em[1, 0].real), float(m.em[0, 0].real)
    op = om.solve_operating_point(P, cond)
    sc = om.Scenario(events=[om.Step(0.5, "Pm", 1e-3), om.Step(0.6, "Pm", -1e-3)], t_end=15.0)
    res = om.simulate(op, sc, controller=design.neural.controller())
    assert res.status == "ok"
    got = _decay_rate(res.t, res.y["omega"], 3.0)
    print(f"EM real part {sigma:+.4f} 1/s predicted, {got:+.4f} 1/s from the run")
    assert abs(got - sigma) <= 0.02, (got, sigma)
    assert abs(got - sigma) < 0.2 * abs(sigma - sigma_open)   # far closer than the open loop's
    assert np.sign(got) == np.sign(sigma)
    # the controller runs with its 20 ms measurement delay (two samples), which the loop's
    # delay states carry: without them the prediction would be off by more than 3x the error
    fz = design.neural
    assert fz.n_delay == 2 and design.neural.controller().Td == 0.02
    pp = plant_pairs(P, O, states.x0, states.u0, [("M2", "delta")])
    blind = frozen_loop_modes(pp.A, *pp.pairs[("M2", "delta")], dataclasses.replace(fz, n_delay=0))
    sigma_blind = float(blind.em[0].real)
    print(f"without the delay states {sigma_blind:+.4f} 1/s")
    assert abs(got - sigma) < 0.3 * abs(sigma - sigma_blind)
    where = "heavy" if cond is om.HEAVY else "light"
    assert f"{sigma_blind:+.3f} at the {where} point" in _doc()
    assert f"{sigma:+.3f} predicted, {got:+.3f} measured at the {where} point" in _doc()  # atlas.md


def test_a_tight_limit_does_not_open_the_loop_at_rest(heavy_map) -> None:
    """The rest command is 0, inside any limits u_min < 0 < u_max: the loop stays closed."""
    _, design, states, _ = heavy_map
    cfg = design.neural.state["config"]
    c = NeuralDampingController("M2", "delta", 0.01, 0.1, u_min=-0.002, f_mode=cfg["f_mode"],
                                Td=cfg.get("Td", 0.0))
    c.controller.load_state_dict(design.neural.state["controller"])   # in place: same storage
    c.adapt_identifier = c.adapt_controller = False
    c.adopt_weights()
    c.reset()
    assert all(c.step(0.0, 0.0) == 0.0 for _ in range(50))
    fz = frozen_neural(c)
    idx = np.flatnonzero(states.ok)
    pp = plant_pairs(P, O, states.x0[idx], states.u0[idx], [("M2", "delta")])
    open_loop = loop_modes(pp.A)
    got = frozen_loop_modes(pp.A, *pp.pairs[("M2", "delta")], fz)
    symmetric = frozen_loop_modes(pp.A, *pp.pairs[("M2", "delta")], design.neural)
    np.testing.assert_array_equal(got.em, symmetric.em)       # the same small-signal loop
    moved = np.abs(got.em - open_loop.em)
    assert np.isfinite(moved).sum() >= 10 and np.all(moved[np.isfinite(moved)] > 0.01)  # closed


def test_the_controller_needs_a_design_with_it_and_the_study_accepts_it(heavy_map) -> None:
    _, _, states, m = heavy_map
    plain = atlas.design_controllers(P, om.HEAVY, O)
    with pytest.raises(atlas.AtlasError, match="neural=True"):
        atlas.small_signal_map(P, O, states, plain, ("neural_frozen",))
    assert "neural_frozen" not in atlas.SMALL_SIGNAL_CONTROLLERS     # the default stays four
    StudySpec(controllers=("none", "neural_frozen")).check()
    StudySpec(controllers=("none", "neural")).check()              # learning online: transient
    with pytest.raises(StudyArgumentError, match="neural_frozen"):
        StudySpec(controllers=("neural_online",)).check()
    online = atlas.small_signal_map(P, O, states, heavy_map[1], ("none", "neural"))
    assert np.isnan(online.zeta_min[1]).all()                       # no eigenvalues
    np.testing.assert_array_equal(online.zeta_min[0], m.zeta_min[0])
    # the other controllers' rows do not depend on whether neural_frozen is asked for too
    four = atlas.small_signal_map(P, O, states, heavy_map[1])
    np.testing.assert_array_equal(four.zeta_min, m.zeta_min[:4])


def test_the_in_memory_atlas_designs_the_neural_controller_when_asked(cache) -> None:
    amap = atlas.small_signal_atlas(P, om.HEAVY, O, n_x=4, n_y=3,
                                    controllers=("lead_lag_fixed", "neural_frozen"))
    assert amap.design.neural is not None and amap.zeta_min.shape == (2, 4, 3)
    d = amap.difference("neural_frozen", "lead_lag_fixed")
    assert np.isfinite(d[amap.feasible]).all()
    assert math.isnan(float(np.nan if amap.feasible.all() else d[~amap.feasible][0]))


def test_a_study_chunk_computes_it_and_its_transient_runs_are_frozen(cache) -> None:
    from owpp_model.study.chunk import ChunkTask, _controller, compute_chunk
    from owpp_model.study.runner import plan_study

    spec = StudySpec(n_x=3, n_y=2, base=om.HEAVY, controllers=("none", "neural_frozen"))
    grid, design, chunks = plan_study(spec)
    assert design.neural is not None
    _, out = compute_chunk(ChunkTask(spec, grid, design, 0, chunks[0]))
    states = atlas.solve_cells(P, O, grid.conditions(chunks[0]))
    want = atlas.small_signal_map(P, O, states, design, spec.controllers)
    np.testing.assert_array_equal(out["zeta_min"], want.zeta_min)
    ctrl = _controller("neural_frozen", design, want, 0)
    assert isinstance(ctrl, NeuralDampingController)
    assert not ctrl.adapt_identifier and not ctrl.adapt_controller


def _z_em(zeta: float, em: complex) -> str:
    """A cell of the design-point table: ``ζ_min; re ± im j``."""
    return f"{zeta:.3f}; {em.real:.3f} ± {abs(em.imag):.3f}j"


def test_the_atlas_doc_states_the_model_s_neural_numbers(cache) -> None:
    """docs/atlas.md, "What neural (frozen) means": the filter, both tables and their prose."""
    text = _doc()
    _, rows = marked_table(DOC.read_text(encoding="utf-8"), "At the design points (ζ_min; EM eigenvalue")
    _, grid_rows = marked_table(DOC.read_text(encoding="utf-8"), "Over the default 40 × 40 grid")
    for cond, name in ((om.HEAVY, "heavy"), (om.LIGHT, "light")):
        design = atlas.design_controllers(P, cond, O, neural=True)
        fz = design.neural
        # "n_d = Td / Ts = 2 samples", "transposed direct form II, n_d + 2 = 4 states"
        nf = max(fz.n_delay + fz.a.size - 1, fz.b.size)
        assert fz.n_delay == 2 and nf == fz.n_delay + 2 == 4
        assert "n_d = Td / Ts = 2 samples" in text and "n_d + 2 = 4 states" in text
        if cond is om.HEAVY:
            a = ", ".join(f"{x:.1f}" for x in fz.a)
            b = ", ".join(f"{x:.3f}" for x in fz.b)
            assert f"At the heavy point a = ({a}) per rad, b = ({b})" in text
        m = atlas.small_signal_map(P, O, atlas.solve_cells(P, O, [cond]), design,
                                   ("none", "lead_lag_fixed", "neural_frozen"))
        row = next(r for r in rows if r[0].startswith(name))
        assert [c.replace("−", "-") for c in row[1:]] == [
            _z_em(m.zeta_min[i, 0], m.em[i, 0]) for i in range(3)], name
        if cond is om.LIGHT:   # "reduces the growth rate from 0.28 to 0.08 1/s only"
            assert f"from {m.em[0, 0].real:.2f} to {m.em[2, 0].real:.2f} 1/s only" in text
            assert m.zeta_min[2, 0] < 0 < m.zeta_min[1, 0]
        else:                  # "damps small signals better than the fixed lead-lag there"
            assert m.zeta_min[2, 0] > m.zeta_min[1, 0]
        am = atlas.small_signal_atlas(P, cond, O, n_x=40, n_y=40,
                                      controllers=("lead_lag_fixed", "neural_frozen"))
        share = {}
        for c in am.controllers:
            v = am.zeta_min[am.controllers.index(c)][am.feasible]
            v = v[np.isfinite(v)]
            share[c] = (f"{100 * np.mean(v > 0):.1f} %", f"{100 * np.mean(v >= 0.1):.1f} %",
                        f"{np.median(v):.3f}")
        d = am.difference("neural_frozen", "lead_lag_fixed")[am.feasible]
        d = d[np.isfinite(d)]
        grow = next(r for r in grid_rows if r[0] == name)
        assert [c.replace("−", "-") for c in grow[1:4]] == list(share["neural_frozen"]), name
        assert grow[4].replace("−", "-").startswith(f"{np.median(d):+.3f} ")
        if cond is om.HEAVY:   # "above at every cell but one, a tie to 1e-13"
            assert "above at every cell but one, a tie to 1e-13" in grow[4]
            assert np.sum(d <= 1e-13) == 1 and abs(d).min() < 1e-13
        else:                  # "below at every cell but one, a tie to 1e-13"
            assert "below at every cell but one, a tie to 1e-13" in grow[4]
            assert np.sum(d >= 0) == 1 and d.max() < 1e-13
        ll = " / ".join(share["lead_lag_fixed"])
        assert f"{ll} at {name}" in text
