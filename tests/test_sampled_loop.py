"""The damping the loop delivers: the sampled, delayed loop's ζ against simulations of that loop.

Every check here compares the analysis with something it cannot tune: the nonlinear
simulator's trajectory (modes identified by the matrix pencil, tests/modal_fit.py),
python-control's discretisation and margins, and the delay written out by hand.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from modal_fit import matrix_pencil

import owpp_model as om
from owpp_model.controllers.lead_lag.controller import (
    NonOscillatoryModeError,
    PairCannotActError,
    pair_matrices,
)
from owpp_model.controllers.margins import loop_margins, open_loop_response
from owpp_model.controllers.sampled_loop import (
    DelayError,
    default_delay,
    delay_samples,
    follow_branch,
    s_plane,
    sampled_loop,
    sampled_loop_matrix,
    tustin,
    zoh,
)
from owpp_model.simulation.scenarios import Scenario, Step

SMALL = Scenario((Step(0.0, "Pm", 1e-4),), t_end=20.0, name="small Pm step")
"""A step that touches no limit (the controllers' limits are opened wide as well)."""


def _designs(lin, op):
    out = []
    for inp in om.CONTROL_INPUTS:
        if inp == "Upss":
            continue
        for y in op.options.outputs():
            try:
                out.append(om.design_lead_lag(lin, inp, y, 0.15))
            except (PairCannotActError, NonOscillatoryModeError):
                continue
    return out + [om.design_pss(lin, "omega"), om.design_pss(lin, "Pe")]


@pytest.fixture(scope="module", params=["light", "heavy"])
def designed(request):
    cond = om.LIGHT if request.param == "light" else om.HEAVY
    op = om.solve_operating_point(om.SystemParams(), cond, om.ModelOptions())
    lin = om.linearize(op)
    ctrls = _designs(lin, op)
    wide = []
    for c in ctrls:
        w = dataclasses.replace(c, u_min=-1e3, u_max=1e3)
        w.design = c.design
        wide.append(w)
    res = om.simulate_batch([op] * len(wide), SMALL, wide, actuator_limits=False, metrics=False)
    return request.param, op, lin, wide, res


def _identified(t, w):
    keep = t >= 1.0
    lam, _ = matrix_pencil(w[keep][::5], 5 * (t[1] - t[0]), 14)
    return lam


def _predicted_omega(lin, c, n: int) -> np.ndarray:
    """Δω at the samples 0 … n-1 of the step SMALL, by iterating the sampled loop's own matrix."""
    A, b, cc, d = pair_matrices(lin, c.input, c.output)
    Phi, Gamma = zoh(A, b, c.Ts)
    M = sampled_loop_matrix(Phi, Gamma, cc, d, *c.discrete_ss(), delay_samples(c.Td, c.Ts))
    ip = lin.input_index("Pm")
    _, Gw = zoh(A, lin.B[:, [ip]], c.Ts)
    assert np.all(lin.D[:, ip] == 0)           # Pm reaches no output algebraically
    E = np.zeros(M.shape[0])
    E[:A.shape[0]] = Gw[:, 0] * SMALL.events[0].value
    xi, out = np.zeros(M.shape[0]), np.empty(n)
    kw = lin.states.index("omega")
    for k in range(n):
        out[k] = xi[kw]
        xi = M @ xi + E
    return out


def test_every_designed_loop_runs_in_the_simulator_as_its_matrix_says(designed):
    """The nonlinear run of a small step equals, sample for sample, the iteration of the sampled
    loop's matrix whose eigenvalues are reported (to 2 % of the swing): the analysed loop is the
    loop that runs, for every designed pair (the continuous loop's does not)."""
    point, op, lin, ctrls, res = designed
    for k, c in enumerate(ctrls):
        if not c.design["stable"]:
            continue
        r = res.run(k)
        pred = _predicted_omega(lin, c, r.t.size)
        w = r.y["omega"] - r.y["omega"][0]
        assert np.max(np.abs(w - pred)) <= 0.02 * np.max(np.abs(w)), (point, c.output, c.input)


def test_every_designed_loop_decays_in_the_simulator_as_its_reported_zeta_says(designed):
    """Issue 21: the reported EM eigenvalue of the sampled loop is in the simulated response
    (decay rate within 0.02 1/s, frequency within 0.03 rad/s), for every designed pair whose EM
    mode has no other mode within 0.1 1/s (two such modes beat over minutes, and one fitted
    mode cannot stand for either: those are counted, and covered by the test above)."""
    point, op, lin, ctrls, res = designed
    assert len(ctrls) >= 20
    worse_cont = close = 0
    for k, c in enumerate(ctrls):
        r = res.run(k)
        assert r.status == "ok" or not c.design["stable"], (c.input, c.output, r.message)
        if not c.design["stable"]:
            continue            # growing: test_a_loop_reported_unstable_grows_in_the_simulator
        em = complex(c.design["em_closed_loop"])
        ev = np.asarray(c.design["closed_loop_eigenvalues"])
        ev = ev[ev.imag >= 0]
        if np.sort(np.abs(ev - em))[1] < 0.1:
            close += 1
            continue
        lam = _identified(r.t, r.y["omega"])
        near = lam[np.argmin(np.abs(lam - em))]
        assert abs(near.real - em.real) <= 0.02, (point, c.output, c.input, em, near)
        assert abs(near.imag - em.imag) <= 0.03, (point, c.output, c.input, em, near)
        ce = complex(c.design["continuous_em"])
        worse_cont += abs(lam[np.argmin(np.abs(lam - ce))].real - ce.real) > 0.02
    # the continuous idealisation misses the simulated decay for several pairs: the test can tell
    assert worse_cont >= 3
    assert close <= 6


def test_a_loop_reported_unstable_grows_in_the_simulator(designed):
    point, op, lin, ctrls, res = designed
    unstable = [k for k, c in enumerate(ctrls) if not c.design["stable"]]
    stable = [k for k, c in enumerate(ctrls) if c.design["stable"]]
    assert stable
    for k in unstable:
        w = res.run(k).y["omega"]       # (a run that diverged stops at its last valid sample)
        n = w.size // 4
        assert np.max(np.abs(w[-n:])) > np.max(np.abs(w[n:2 * n])), ctrls[k].output
    for k in unstable + stable:
        assert ctrls[k].design["stable"] == (ctrls[k].design["zeta_min"] > 0)


def test_a_measurement_delay_runs_in_the_simulator_as_analysed():
    """With 20 and 50 ms of delay the single and the batched simulators agree bit for bit, and the
    delay changes the run as much as the analysis says (the delayed loop's EM mode is found)."""
    op = om.solve_operating_point(om.SystemParams(), om.LIGHT, om.ModelOptions())
    lin = om.linearize(op)
    base = om.design_lead_lag(lin, "M2", "delta", 0.15, Td=0.0)
    runs = []
    for Td in (0.0, 0.02, 0.05):
        c = dataclasses.replace(base, Td=Td, u_min=-1e3, u_max=1e3)
        single = om.simulate(op, SMALL, c, actuator_limits=False)
        batch = om.simulate_batch([op], SMALL, [c], actuator_limits=False).run(0)
        np.testing.assert_array_equal(single.y["omega"], batch.y["omega"])
        em = sampled_loop(lin, c).em
        lam = _identified(single.t, single.y["omega"])
        assert np.min(np.abs(lam - em)) < 0.02
        runs.append(single.y["omega"])
    assert not np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[1], runs[2])


def test_the_loop_matrix_is_python_controls_discretisation():
    """Phi, Gamma from c2d(zoh) and the controller from c2d(tustin); eigenvalues of the loop agree."""
    import control

    op = om.solve_operating_point(om.SystemParams(), om.HEAVY, om.ModelOptions())
    lin = om.linearize(op)
    c = om.design_lead_lag(lin, "M2", "Vm", 0.15)
    A, b, cc, d = pair_matrices(lin, "M2", "Vm")
    Phi, Gamma = zoh(A, b, c.Ts)
    P = control.c2d(control.ss(A, b, cc, 0.0), c.Ts, "zoh")
    np.testing.assert_allclose(Phi, P.A, atol=1e-12)
    np.testing.assert_allclose(Gamma, P.B, atol=1e-12)
    H = control.c2d(control.ss(*c.continuous_ss()), c.Ts, "tustin")
    Ad, Bd, Cd, Dd = tustin(*c.continuous_ss(), c.Ts)
    zh = np.exp(0.7j * c.Ts)
    mine = Dd + Cd @ np.linalg.solve(zh * np.eye(Ad.shape[0]) - Ad, Bd)
    assert mine == pytest.approx(complex(H(zh)), abs=1e-9)


def test_margins_agree_with_python_control_and_the_delay_margin_is_what_destabilises():
    import control

    for cond in (om.LIGHT, om.HEAVY):
        lin = om.linearize(om.solve_operating_point(om.SystemParams(), cond, om.ModelOptions()))
        for c in (om.design_lead_lag(lin, "M2", "delta", 0.15), om.design_pss(lin, "omega")):
            m = loop_margins(lin, c)
            assert m.stable
            # python-control's own loop: the plant with the one-sample-late feed-through, the
            # controller's Tustin realisation, the delay as z^-n, in negative feedback -L
            i, j = lin.input_index(c.input), lin.output_index(c.output)
            P = control.c2d(control.ss(lin.A, lin.B[:, [i]], lin.C[[j], :], 0.0), c.Ts, "zoh")
            G = control.parallel(P, control.ss([[0.0]], [[1.0]], [[lin.D[j, i]]], 0.0, c.Ts))
            H = control.c2d(control.ss(*c.continuous_ss()), c.Ts, "tustin")
            nd = delay_samples(c.Td, c.Ts)
            L = -(H * G * (control.tf([1.0], [1.0] + [0.0] * nd, c.Ts) if nd else 1))
            w = np.array([0.5, 2.0, 5.0])
            np.testing.assert_allclose(-open_loop_response(lin, c, w),
                                       [complex(L(np.exp(1j * x * c.Ts))) for x in w], atol=1e-9)
            gm, pm, _, _, wgc, _ = control.stability_margins(L, returnall=True)
            k = int(np.argmin(np.abs(wgc - m.crossover_rad_s)))
            assert wgc[k] == pytest.approx(m.crossover_rad_s, rel=1e-3)
            assert pm[k] == pytest.approx(m.pm_deg, abs=0.5)     # python-control's frd method
            assert min(abs(20 * np.log10(gm) - m.gm_down_db)) < 0.05
            # the delay margin: one sample less keeps the loop stable, one more destabilises it
            n_dm = m.dm_s / c.Ts
            for extra, stable in ((int(np.floor(n_dm)) - 1, True), (int(np.ceil(n_dm)) + 1, False)):
                late = dataclasses.replace(c, Td=c.Td + extra * c.Ts)
                late.design = c.design
                assert sampled_loop(lin, late).stable == stable, (extra, m.dm_s)


def test_the_em_mode_is_followed_from_the_open_loop_through_a_participation_tie():
    """Two modes crossing in participation cannot swap the EM mode: the branch is continuous."""
    # two decoupled oscillators; the gain moves the first (the "EM" one) onto the other's damping
    def at(kappas):
        out = []
        for k in kappas:
            a = np.array([[-0.1 - 0.5 * k, 2.0], [-2.0, -0.1 - 0.5 * k]])
            b = np.array([[-0.3, 3.0], [-3.0, -0.3]])
            out.append(np.block([[a, np.zeros((2, 2))], [np.zeros((2, 2)), b]]))
        return np.array(out)

    lam, crossing = follow_branch(at, complex(-0.1, 2.0), discrete=False)
    assert lam == pytest.approx(complex(-0.6, 2.0), abs=1e-9) and not crossing


def test_default_delays_and_bad_delays():
    assert default_delay("Upss", "omega") == 0.0 and default_delay("M2", "Vm") == 0.0
    assert default_delay("M2", "delta") == 0.02 and default_delay("Pw", "omega") == 0.02
    with pytest.raises(DelayError, match="whole number of sample periods"):
        delay_samples(0.015, 0.01)
    with pytest.raises(DelayError, match="≥ 0"):
        delay_samples(-0.01, 0.01)


def test_a_dead_beat_loop_state_is_damped_not_nan():
    assert s_plane(np.array([0.0]), 0.01).real[0] < -1e4
    M = sampled_loop_matrix(np.eye(1) * 0.5, np.ones((1, 1)), np.ones((1, 1)), 0.0,
                            np.zeros((1, 1)), np.zeros(1), np.zeros(1), 0.0, 2)
    assert M.shape == (5, 5) and np.all(np.isfinite(M))


def test_a_design_is_reached_only_when_no_rival_mode_swings_the_rotor_less_damped():
    """Issue 21: a participation tie must not let a residue design call itself done while a mode
    that swings the rotor as much is weaker than the target (then design_lead_lag optimises)."""
    from owpp_model.analysis.eigen import eigen
    from owpp_model.controllers.lead_lag import controller as LL

    lin = om.linearize(om.solve_operating_point(om.SystemParams(), om.LIGHT, om.ModelOptions()))
    found = 0
    for out in ("delta", "omega", "Pe"):
        c = LL.residue_lead_lag(lin, "M2", out, 0.15)
        A, b, cc, d = pair_matrices(lin, "M2", out)
        Phi, Gamma = zoh(A, b, c.Ts)
        m = eigen(sampled_loop_matrix(Phi, Gamma, cc, d, *c.discrete_ss(), delay_samples(c.Td, c.Ts)))
        lam = s_plane(m.eigenvalues, c.Ts)
        share = m.participation[0] + m.participation[1]
        k_em = int(np.argmin(np.abs(lam - c.design["em_closed_loop"])))
        for zeta in (0.15, 0.6, 0.9):      # the rule asked about stricter targets too
            weak = sorted(complex(lam[k]) for k in range(lam.size) if k != k_em
                          and lam[k].imag > 1e-6 and share[k] >= 0.5 * share[k_em]
                          and -lam[k].real / abs(lam[k]) < zeta)
            got = sorted(LL.rival_modes(lin, c, zeta))
            np.testing.assert_allclose(got, weak, atol=1e-9)
            found += len(weak)
        assert c.design["reached"] == (c.design["achieved_zeta"] >= 0.15 - 1e-9
                                       and c.design["stable"] and not c.design["rival_modes"])
    assert found >= 1      # the rule finds rivals where they exist
