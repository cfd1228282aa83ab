"""Best pair by what a controller achieves (issue 11, item 4)."""

from __future__ import annotations

import pytest

import owpp_model as om
from owpp_model.controllers.best_pair import NoActingPairError, best_pair
from owpp_model.simulation import scenarios as S

P0 = om.SystemParams()


@pytest.fixture(scope="module")
def heavy_run():
    op = om.solve_operating_point(P0, om.HEAVY)
    return op, best_pair(op, S.paper_nonlinear_heavy())


def test_pick_keeps_synchronism_in_its_own_run(heavy_run):
    op, r = heavy_run
    pick = r.pick
    assert pick.stage == "simulated" and pick.status == "ok"
    again = om.simulate(op, S.paper_nonlinear_heavy(), pick.controller)   # independent re-run
    assert again.status == "ok"
    assert again.metrics["itae_omega"] == pytest.approx(pick.itae, rel=1e-12)
    assert "keeps synchronism" in r.reason and pick.output in r.reason


def test_a_pair_that_loses_synchronism_never_ranks_above_one_that_keeps_it(heavy_run):
    op, r = heavy_run
    few = best_pair(op, S.paper_nonlinear_heavy(), n_simulate=2)     # simulate fewer designed pairs
    # a 14-cycle fault at the infinite bus makes one designed pair slip (the paper run no longer
    # does since the designs are made for the sampled loop that runs)
    slip = best_pair(op, S.fault("infinite_bus", 14.0))
    for res in (r, few, slip):
        sim = [p for p in res.ranking if p.stage == "simulated"]
        lost = [p for p in sim if p.status != "ok"]
        kept = [p for p in sim if p.status == "ok"]
        assert kept and max(p.place for p in kept) < min((p.place for p in lost), default=10**6)
        assert all("loses synchronism" in p.reason for p in lost)
        assert [p.t_end for p in lost] == sorted((p.t_end for p in lost), reverse=True)
    assert any(p.status == "pole_slip" for p in slip.ranking), "the long fault makes a pair slip"
    assert few.pick.status == "ok"
    # simulating more candidates can only find a pick at least as good (lower cost)
    assert r.pick.cost <= few.pick.cost + 1e-12


def test_ranking_is_complete_ordered_and_explained(heavy_run):
    op, r = heavy_run
    lin = om.linearize(op)
    n_pairs = len([i for i in om.CONTROL_INPUTS if i in lin.inputs]) * len(lin.outputs)
    assert len(r.ranking) == n_pairs and [p.place for p in r.ranking] == list(range(1, n_pairs + 1))
    stages = [p.stage for p in r.ranking]
    order = {"simulated": 0, "designed": 1, "screened": 2, "cannot act": 3}
    assert [order[s] for s in stages] == sorted(order[s] for s in stages)
    dead = [p for p in r.ranking if p.stage == "cannot act"]
    assert {p.input for p in dead} == {"M1", "delta1", "Qw"}       # zero residue (docs/model.md)
    assert all(p.reason.endswith(".") and len(p.reason) > 30 for p in r.ranking)
    ok = [p for p in r.ranking if p.status == "ok"]
    assert [p.cost for p in ok] == sorted(p.cost for p in ok)


def test_no_acting_pair_is_a_named_error():
    op = om.solve_operating_point(P0, om.LIGHT)
    with pytest.raises(NoActingPairError, match="every residue is zero"):
        best_pair(op, S.step_Pm(0.01), inputs=("M1", "delta1", "Qw"))
