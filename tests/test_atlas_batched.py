"""The transient atlas through the batched simulator: ``run_batched`` against ``run_each``.

On a 4 x 3 grid at the default atlas axes (Pw x P over the feasible range at the light
point) with none, the PSS and the fixed lead-lag, the batched cells, the lockstep CCTs and
a study chunk equal the single-run loop's bit for bit (NaN where both are NaN); so do
cells and CCTs with the pre-trained neural controller (SGD and Adam), batched with the others.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model import atlas
from owpp_model.atlas import transient
from owpp_model.study import StudySpec
from owpp_model.study.chunk import ChunkTask, compute_chunk

P = om.SystemParams()
O = om.ModelOptions()
FAULT = atlas.FaultSpec(t=0.2, t_end=2.5)


@pytest.fixture(scope="module")
def pairs():
    """(operating point, controller) for every feasible cell of a 4 x 3 grid and 3 controllers."""
    grid = atlas.atlas_grid(P, om.LIGHT, O, n_x=4, n_y=3)
    d = atlas.design_controllers(P, om.LIGHT, O)
    states = atlas.solve_cells(P, O, grid.conditions())
    ops = [om.solve_operating_point(P, c, O)
           for c, ok in zip(grid.conditions(), states.ok, strict=True) if ok]
    assert len(ops) >= 10
    return [(op, c) for op in ops for c in (None, d.pss, d.lead_lag)]


def _same(a: dict, b: dict) -> bool:
    """Dict equality, NaN equal to NaN."""
    return a.keys() == b.keys() and all(
        x == y or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
        for x, y in ((a[k], b[k]) for k in a))


class _Hold:
    """A controller the batched simulator does not step (a constant zero command on M2)."""

    input, output, Ts, u_min, u_max = "M2", "delta", 0.01, -0.1, 0.1

    def reset(self) -> None:
        pass

    def step(self, y: float, omega: float) -> float:
        return 0.0

    def applied(self, u: float) -> None:
        pass


def test_batched_cells_equal_the_single_runs_bit_for_bit(pairs, monkeypatch) -> None:
    """Two fault durations (one loses synchronism in places), one batch call for them all."""
    jobs = [(op, FAULT.scenario(P.f0, dur), c) for dur in (0.14, 0.4) for op, c in pairs]
    calls: list[int] = []
    real = transient.simulate_batch
    monkeypatch.setattr(transient, "simulate_batch",
                        lambda ops, *a, **k: calls.append(len(ops)) or real(ops, *a, **k))
    got = atlas.run_batched(jobs)
    want = atlas.run_each(jobs)
    assert calls == [len(jobs)]
    assert len(got) == len(want) and all(_same(g, w) for g, w in zip(got, want, strict=True))
    status = {w["status"] for w in want}
    assert "ok" in status and "pole_slip" in status      # both branches of the cell compared
    assert any(w["time_at_limit_s"] > 0 for w in want if w["status"] == "ok")
    assert all(math.isnan(w["itae_omega"]) for w in want if w["status"] != "ok")


def test_jobs_that_cannot_share_a_batch_are_grouped_split_or_run_alone(pairs, monkeypatch) -> None:
    """Other params, another t_end, a batch limit and a controller the batch does not step."""
    op, ctrl = pairs[1]
    other = om.solve_operating_point(dataclasses.replace(P, D=2.0), om.LIGHT, O)
    long_run = dataclasses.replace(FAULT, t_end=3.0).scenario(P.f0)
    sc = FAULT.scenario(P.f0)
    jobs = [(op, sc, ctrl), (other, sc, None), (op, long_run, None), (op, sc, _Hold()),
            (op, sc, None), (other, sc, ctrl), (op, sc, pairs[2][1])]
    groups, alone = transient.batch_groups(jobs)
    assert groups == [[0, 4, 6], [1, 5], [2]] and alone == [3]
    calls: list[int] = []
    real = transient.simulate_batch
    monkeypatch.setattr(transient, "simulate_batch",
                        lambda ops, *a, **k: calls.append(len(ops)) or real(ops, *a, **k))
    got = atlas.run_batched(jobs, max_batch=2)
    assert calls == [2, 1, 2, 1]
    want = atlas.run_each(jobs)
    assert all(_same(g, w) for g, w in zip(got, want, strict=True))
    with pytest.raises(atlas.AtlasError, match="max_batch"):
        atlas.run_batched(jobs, max_batch=0)
    assert atlas.run_batched([]) == []


@pytest.fixture(scope="module")
def neural_pairs(pairs, tmp_path_factory):
    """The grid's points with the light point's pre-trained neural controller (shipped weights),
    one object for every cell, and an Adam variant of it on a few cells."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("OWPP_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        light = om.solve_operating_point(P, om.LIGHT, O)
        nn = om.pretrained_controller(P, light, save=False)
    adam = om.NeuralDampingController(weights=nn.state_dict(), f_mode=nn.f_mode, optimizer="adam",
                                      Td=nn.Td)           # the weights fix the delay
    ops = [op for op, c in pairs if c is None]            # each feasible point once
    return [(op, nn) for op in ops] + [(op, adam) for op in ops[::3]]


def test_batched_neural_cells_and_ccts_equal_the_looped_ones(neural_pairs, pairs, monkeypatch) -> None:
    """Neural jobs share one batch with the others (issue 14: the neural controller batched)."""
    jobs = [(op, FAULT.scenario(P.f0, dur), c) for dur in (0.14, 0.4)
            for op, c in neural_pairs + pairs[:6]]
    calls: list[int] = []
    real = transient.simulate_batch
    monkeypatch.setattr(transient, "simulate_batch",
                        lambda ops, *a, **k: calls.append(len(ops)) or real(ops, *a, **k))
    assert transient.batch_groups(jobs) == ([list(range(len(jobs)))], [])
    got = atlas.run_batched(jobs)
    want = atlas.run_each(jobs)
    assert calls == [len(jobs)]
    assert all(_same(g, w) for g, w in zip(got, want, strict=True))
    assert {w["status"] for w in want} >= {"ok", "pole_slip"}
    tol, upper = 0.04, 0.45
    sub = neural_pairs[:4]
    assert (atlas.critical_clearing_times(sub, FAULT, tol=tol, upper=upper)
            == atlas.critical_clearing_times(sub, FAULT, tol=tol, upper=upper, run_many=atlas.run_each))


def test_batched_ccts_equal_the_looped_ones(pairs) -> None:
    tol, upper = 0.02, 0.45
    got = atlas.critical_clearing_times(pairs, FAULT, tol=tol, upper=upper)       # run_batched
    want = atlas.critical_clearing_times(pairs, FAULT, tol=tol, upper=upper, run_many=atlas.run_each)
    assert got == want
    assert {r["cct_bound"] for r in want} >= {"", "upper"}     # some bisected, some at the bound


def test_a_study_chunk_is_the_same_through_either_path() -> None:
    spec = StudySpec(n_x=4, n_y=3, controllers=("none", "pss", "lead_lag_fixed"), transient=True,
                     fault=FAULT, cct_tol=0.05, cct_upper=0.4, chunk_cells=12)
    grid = atlas.atlas_grid(spec.params, spec.base, spec.options, n_x=4, n_y=3)
    design = atlas.design_controllers(spec.params, spec.design_point, spec.options)
    task = ChunkTask(spec, grid, design, 0, np.arange(grid.size))
    _, got = compute_chunk(task)
    _, want = compute_chunk(task, run_many=atlas.run_each)
    assert got.keys() == want.keys()
    for key, w in want.items():
        g = got[key]
        assert g.dtype == w.dtype and g.shape == w.shape, key
        if w.dtype.kind == "f":
            assert np.array_equal(g, w, equal_nan=True), key
        else:
            assert np.array_equal(g, w), key
    assert np.isfinite(got["cct_s"][:, got["feasible"]]).all()
