"""Input-output selection (issue 3): PBH measures, their invariances, the Fig. 3 sweep.

The checks rest on facts that hold whatever the numbers are: structural zeros
derived from the circuit, inequalities that follow from the definition of a
singular value, invariance of eigenvector-free quantities, and equality of the
batched sweep with the one-point-at-a-time pipeline.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import owpp_model as om
from owpp_model.analysis.selection import rescale, scaling_demo, sigma_min_limit
from owpp_model.analysis.sweep import fig3_sweep, sweep
from owpp_model.analysis.sweep_ranges import sweep_conditions, wind_ramp

P0 = om.SystemParams()
EPS = np.finfo(float).eps
FRAMES = [om.ModelOptions(), om.ModelOptions(converter_frame="network")]
CONDS = [om.LIGHT, om.HEAVY, om.OperatingConditions(P=0.25, Pw=0.6, Qw=-0.1)]


def analyse(cond: om.OperatingConditions, opts: om.ModelOptions | None = None,
            params: om.SystemParams = P0):
    lin = om.linearize(om.solve_operating_point(params, cond, opts))
    modes = om.modal_analysis(lin)
    return lin, modes, om.pbh_measures(lin, modes.em, modes)


def roundoff(lin: om.LinearModel) -> float:
    """What 'zero' means for σ_min(λI - A): a few hundred ulps of ||A||."""
    return 1e3 * EPS * np.linalg.norm(lin.A, 2)


# --------------------------------------------------------------- structural zeros


@pytest.mark.parametrize("opts", FRAMES, ids=["machine", "network"])
@pytest.mark.parametrize("cond", CONDS, ids=["light", "heavy", "mixed"])
def test_inputs_that_cannot_act_have_zero_measures(cond, opts):
    """δ1, and with a constant-power wind farm M1 and Qw, cannot move the EM mode.

    Why: the converters are lossless and the farm injects exactly Pw, so the
    power entering the DC link is Pw whatever the rectifier's M1 or the farm's
    Qw are; they only change |V1| offshore, which feeds nothing back. δ1 sets
    the phase of the offshore island, which is asynchronous with the onshore
    grid, so no onshore quantity depends on it at all. Their columns of B are
    therefore exactly zero and [λI - A, b] = [λI - A, 0] is rank deficient.
    """
    lin, _, meas = analyse(cond, opts)
    tol = roundoff(lin)
    for name in ("M1", "delta1", "Qw"):
        i = meas.inputs.index(name)
        assert np.all(lin.b(name) == 0.0)
        assert meas.controllability[i] <= tol
        assert meas.ctrl_geom[i] == 0.0
        assert np.all(meas.residues[:, i] == 0.0)
    # The others act, by orders of magnitude more than round-off.
    for name in ("M2", "delta2", "Pw", "Upss"):
        assert meas.controllability[meas.inputs.index(name)] > 1e5 * tol


@pytest.mark.parametrize("cond", CONDS[:2], ids=["light", "heavy"])
def test_a_voltage_dependent_wind_farm_gives_m1_and_qw_a_path_but_not_delta1(cond):
    """With S = (Pw + jQw)|V1|^2, M1 and Qw change |V1| and so the DC-link power."""
    lin, _, meas = analyse(cond, om.ModelOptions(wind_model="constant_impedance"))
    tol = roundoff(lin)
    for name in ("M1", "Qw"):
        assert meas.controllability[meas.inputs.index(name)] > 1e5 * tol
        assert meas.ctrl_geom[meas.inputs.index(name)] > 1e-4
    i = meas.inputs.index("delta1")
    assert meas.controllability[i] <= tol and meas.ctrl_geom[i] == 0.0


def test_without_hvdc_only_the_pss_input_remains_and_acts():
    lin, _, meas = analyse(om.OperatingConditions(P=0.6), om.ModelOptions(hvdc=False))
    assert meas.inputs == ("Upss",)
    assert meas.controllability[0] > 1e-4
    assert "Vdc" not in meas.outputs


# --------------------------------------------------------------- inequalities


feasible_points = st.tuples(st.floats(0.0, 0.9), st.floats(0.0, 1.3), st.floats(-0.3, 0.5),
                            st.sampled_from(FRAMES + [om.ModelOptions(wind_model="constant_impedance")]))


@settings(max_examples=60, deadline=None)
@given(point=feasible_points)
def test_sigma_min_is_bounded_by_the_eigenvector_projection_and_by_its_limit(point):
    """σ_min(M) = min_{|u|=1} |u^H M|; u = w/|w| (w(λI-A) = 0) gives |w b|/|w|.

    Likewise on the right with v for the output test. And σ_min grows with the
    gain on b towards sigma_min_limit, never beyond it.
    """
    P, Pw, Qw, opts = point
    try:
        lin, modes, meas = analyse(om.OperatingConditions(P=P, Pw=Pw, Qw=Qw), opts)
    except om.InfeasibleOperatingPointError:
        assume(False)
    k = modes.em_index
    v, w = modes.right[:, k], modes.left[k, :]
    L = modes.em * np.eye(lin.A.shape[0]) - lin.A
    slack = roundoff(lin)
    for i, name in enumerate(meas.inputs):
        b = lin.b(name)
        assert meas.controllability[i] <= abs(w @ b) / np.linalg.norm(w) + slack
        assert meas.controllability[i] <= sigma_min_limit(L, b, "input") + slack
    for j, name in enumerate(meas.outputs):
        c = lin.c(name)
        assert meas.observability[j] <= abs(c @ v) / np.linalg.norm(v) + slack
        assert meas.observability[j] <= sigma_min_limit(L, c, "output") + slack


def test_sigma_min_approaches_its_limit_for_a_large_gain_and_the_bound_for_a_small_one():
    lin, modes, _ = analyse(om.LIGHT)
    L = modes.em * np.eye(5) - lin.A
    k = modes.em_index
    w = modes.left[k]
    for name in ("M2", "delta2", "Pw", "Upss"):
        b = lin.b(name)
        gains = (1e-6, 1e-3, 1.0, 10.0, 1e3)
        sig = [np.linalg.svd(np.column_stack([L, g * b]), compute_uv=False)[-1] for g in gains]
        assert np.all(np.diff(sig) >= -1e-15)                       # monotone in the gain
        # (beyond g ~ 1e3 the column dwarfs L and round-off, eps * g |b|, takes over)
        assert sig[-1] == pytest.approx(sigma_min_limit(L, b), rel=1e-5)
        assert sig[0] == pytest.approx(1e-6 * abs(w @ b) / np.linalg.norm(w), rel=1e-3)


def test_sigma_min_limit_rejects_a_bad_side():
    with pytest.raises(ValueError, match="side"):
        sigma_min_limit(np.eye(2), np.ones(2), "sideways")


# --------------------------------------------------------------- invariances


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_measures_do_not_depend_on_eigenvector_normalisation(seed):
    rng = np.random.default_rng(seed)
    lin, modes, ref = analyse(om.HEAVY)
    n = len(modes.eigenvalues)
    alpha = rng.normal(size=n) + 1j * rng.normal(size=n)           # v_k -> alpha_k v_k
    beta = (rng.normal(size=n) + 1j * rng.normal(size=n)) * 10.0 ** rng.uniform(-3, 3, n)
    scaled = dataclasses.replace(modes, right=modes.right * alpha[None, :],
                                 left=modes.left * beta[:, None])   # w v != 1 now
    got = om.pbh_measures(lin, modes.em, scaled)
    for field in ("controllability", "observability", "ctrl_geom", "obs_geom", "residues"):
        a, b = getattr(ref, field), getattr(got, field)
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-14, err_msg=field)


def test_residues_are_the_eigenvalue_sensitivity_to_feedback():
    """dλ/dK for u_i = K y_j is R_ji: check against a finite difference of eig(A + K b c)."""
    lin, modes, meas = analyse(om.LIGHT)
    for inp, out in (("M2", "delta"), ("delta2", "omega"), ("Pw", "Pe"), ("Upss", "Vt")):
        b, c = lin.b(inp), lin.c(out)
        h = 1e-6 * np.linalg.norm(lin.A, 2) / np.linalg.norm(np.outer(b, c), 2)

        def em_with(gain: float, b=b, c=c) -> complex:
            lam = np.linalg.eigvals(lin.A + gain * np.outer(b, c))
            return lam[np.argmin(np.abs(lam - modes.em))]

        dlam = (em_with(h) - em_with(-h)) / (2 * h)                 # central difference
        R = meas.residues[meas.outputs.index(out), meas.inputs.index(inp)]
        assert abs(dlam - R) <= 1e-5 * abs(R)


def test_units_and_state_coordinates_change_different_measures():
    """The documented invariances (docs/selection.md), numerically."""
    lin, modes, ref = analyse(om.LIGHT)
    deg = math.pi / 180
    i2, iM = ref.inputs.index("delta2"), ref.inputs.index("M2")
    # An input unit (delta2 in degrees): cosine unchanged, residue scaled exactly, σ_min changed.
    m = om.pbh_measures(rescale(lin, inputs={"delta2": deg}), modes.em)
    assert m.ctrl_geom[i2] == pytest.approx(ref.ctrl_geom[i2], rel=1e-10)
    np.testing.assert_allclose(m.residues[:, i2], deg * ref.residues[:, i2], rtol=1e-10)
    assert m.controllability[i2] < 0.1 * ref.controllability[i2]
    # A state coordinate (Efd / KA): eigenvalues and residues unchanged, cosines and σ_min change.
    s = rescale(lin, states={"Efd": 1.0 / P0.KA})
    ms = om.modal_analysis(s)
    np.testing.assert_allclose(ms.eigenvalues, modes.eigenvalues, rtol=1e-9)
    m = om.pbh_measures(s, ms.em, ms)
    np.testing.assert_allclose(m.residues, ref.residues, rtol=1e-7, atol=1e-12)
    assert m.ctrl_geom[iM] > 10 * ref.ctrl_geom[iM]
    assert abs(m.controllability[iM] - ref.controllability[iM]) > 0.5 * ref.controllability[iM]


def test_scaling_demo_shows_the_unit_effects_behind_claims_1_and_2():
    lin, modes, _ = analyse(om.LIGHT)
    rows = {(r.case, r.signal): r for r in scaling_demo(lin, modes.em, modes)}
    base = "as built (pu, rad)"
    # Claim 2: δ has the largest σ_min and ω the smallest only because ω is in pu;
    # in rad/s the paper's measure ranks ω above δ (they are one signal, δ' = ω0 ω).
    assert rows[(base, "delta")].sigma_min > 50 * rows[(base, "omega")].sigma_min
    w_rad = rows[("omega output in rad/s", "omega")].sigma_min
    assert w_rad > rows[("omega output in rad/s", "delta")].sigma_min
    # Residues δ/ω differ by exactly ω0/|λ| (c_δ v = ω0 c_ω v / λ).
    ratio = rows[(base, "delta")].residue / rows[(base, "omega")].residue
    assert ratio == pytest.approx(P0.omega0 / abs(modes.em), rel=1e-9)
    # Claim 1: δ2 beats M2 in σ_min in radians, loses in degrees.
    assert rows[(base, "delta2")].sigma_min > rows[(base, "M2")].sigma_min
    deg = "delta2 in degrees"
    assert rows[(deg, "delta2")].sigma_min < rows[(deg, "M2")].sigma_min
    # M2's measure is saturated: a gain of 1000 raises the residue 1000 times, σ_min by < 5 %.
    g = rows[("actuator gain 1000 on M2", "M2")]
    assert g.residue == pytest.approx(1000 * rows[(base, "M2")].residue, rel=1e-9)
    assert g.sigma_min < 1.05 * rows[(base, "M2")].sigma_min
    assert g.sigma_min == pytest.approx(g.limit, rel=1e-5)
    for r in rows.values():
        assert r.sigma_min <= min(r.bound, r.limit) * (1 + 1e-9) + 1e-12


def test_rescale_rejects_bad_factors_and_names():
    lin, _, _ = analyse(om.LIGHT)
    with pytest.raises(ValueError, match="non-zero"):
        rescale(lin, inputs={"M2": 0.0})
    with pytest.raises(ValueError, match="finite"):
        rescale(lin, outputs={"delta": float("nan")})
    with pytest.raises(ValueError, match="unknown state"):
        rescale(lin, states={"theta": 2.0})
    with pytest.raises(ValueError, match="unknown input"):
        rescale(lin, inputs={"Pz": 2.0})


# --------------------------------------------------------------- ranking


@pytest.mark.parametrize("by", ["geometric", "paper", "residue"])
def test_rank_pairs_sorts_by_the_chosen_criterion(by):
    _, _, meas = analyse(om.LIGHT)
    r = om.rank_pairs(meas, by=by)
    assert r.by == by
    assert len(r.pairs) == len(meas.inputs) * len(meas.outputs)
    assert len(set(r.pairs)) == len(r.pairs)
    key = {"geometric": r.joint, "paper": r.paper, "residue": r.residue_abs}[by]
    assert np.all(np.diff(key) <= 0)
    inp, out = r.pairs[0]
    i, j = meas.inputs.index(inp), meas.outputs.index(out)
    assert r.paper[0] == pytest.approx(meas.controllability[i] * meas.observability[j])
    assert r.joint[0] == pytest.approx(meas.ctrl_geom[i] * meas.obs_geom[j])
    assert r.residue_abs[0] == pytest.approx(abs(meas.residues[j, i]))


def test_rank_pairs_default_is_geometric_and_bad_criterion_raises():
    _, _, meas = analyse(om.LIGHT)
    assert om.rank_pairs(meas).by == "geometric"
    with pytest.raises(ValueError, match="by="):
        om.rank_pairs(meas, by="vibes")


# --------------------------------------------------------------- the sweep


def pointwise(params, cond, opts):
    """The one-point pipeline the dashboard uses; None when infeasible."""
    try:
        op = om.solve_operating_point(params, cond, opts)
    except om.InfeasibleOperatingPointError as e:
        return str(e)
    lin = om.linearize(op)
    modes = om.modal_analysis(lin)
    return lin, modes, om.pbh_measures(lin, modes.em, modes)


SWEEP_CASES = [
    ("Pw ramp, light", om.LIGHT, om.ModelOptions(), dict(Pw=np.linspace(0, 0.9, 13),
                                                       Qw=np.linspace(0, 0.1, 13))),
    ("Pw past the limit", om.LIGHT, om.ModelOptions(), dict(Pw=np.linspace(0.5, 1.6, 12))),
    ("P sweep with infeasible end", om.HEAVY, om.ModelOptions(converter_frame="network"),
     dict(P=np.linspace(-0.1, 1.0, 12))),
    ("Qw alone, constant impedance", om.LIGHT, om.ModelOptions(wind_model="constant_impedance"),
     dict(Qw=np.linspace(-0.4, 0.6, 9))),
    ("unity pf (warm-started)", dataclasses.replace(om.LIGHT, Pw=0.5),
     om.ModelOptions(inverter_target="unity_pf"), dict(Pw=np.linspace(0.1, 0.6, 8))),
    ("no HVDC", om.OperatingConditions(P=0.5), om.ModelOptions(hvdc=False),
     dict(P=np.linspace(0.1, 1.2, 8))),
]


@pytest.mark.parametrize("name, base, opts, ranges", SWEEP_CASES, ids=[c[0] for c in SWEEP_CASES])
def test_sweep_equals_the_point_by_point_computation(name, base, opts, ranges):
    res = sweep(P0, base, opts, **ranges)
    axis, conds = sweep_conditions(base, **ranges)
    assert res.axis == axis and len(res) == len(conds)
    for k, c in enumerate(conds):
        assert (res.Pw[k], res.Qw[k], res.P[k]) == (c.Pw, c.Qw, c.P)
        ref = pointwise(P0, c, opts)
        if isinstance(ref, str):
            assert not res.feasible[k]
            assert res.errors[k] == ref
            assert np.isnan(res.em[k].real) and np.isnan(res.em[k].imag)
            for arr in (res.controllability[k], res.observability[k], res.ctrl_geom[k],
                        res.obs_geom[k], res.em_damping[k:k + 1], res.em_freq_hz[k:k + 1]):
                assert np.all(np.isnan(arr))
            with pytest.raises(ValueError, match="infeasible"):
                res.point(k)
            continue
        lin, modes, meas = ref
        assert res.feasible[k] and res.errors[k] == ""
        np.testing.assert_allclose(res.eigenvalues[k], modes.eigenvalues, rtol=1e-10, atol=1e-12)
        assert res.em[k] == pytest.approx(modes.em, rel=1e-12)
        assert res.em_damping[k] == pytest.approx(modes.damping[modes.em_index], rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(res.x0[k], lin.op.x0, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(res.u0[k], lin.op.u0, rtol=1e-13, atol=1e-14)
        got = res.point(k)
        assert got.inputs == meas.inputs and got.outputs == meas.outputs
        tol = roundoff(lin)
        np.testing.assert_allclose(got.controllability, meas.controllability, rtol=1e-8, atol=tol)
        np.testing.assert_allclose(got.observability, meas.observability, rtol=1e-8, atol=tol)
        np.testing.assert_allclose(got.ctrl_geom, meas.ctrl_geom, rtol=1e-8, atol=1e-15)
        np.testing.assert_allclose(got.obs_geom, meas.obs_geom, rtol=1e-8, atol=1e-15)
        np.testing.assert_allclose(got.residues, meas.residues, rtol=1e-8, atol=1e-14)


def test_infeasible_points_are_kept_with_their_reason():
    res = sweep(P0, om.LIGHT, P=np.linspace(0.0, 1.2, 25))
    assert len(res) == 25
    assert res.feasible[0] and not res.feasible[-1]
    bad = [e for e, ok in zip(res.errors, res.feasible, strict=True) if not ok]
    assert bad and all(bad)
    assert any("modulation index M2" in e for e in bad)
    assert any("line X3" in e for e in bad)
    d = res.as_dict()
    assert d["em_re"][-1] is None and d["errors"][-1] == res.errors[-1]


def test_fig3_sweep_ramps_pw_and_qw_together_from_zero():
    res = fig3_sweep(P0, om.HEAVY, n=11)
    np.testing.assert_allclose(res.Pw, np.linspace(0, 1.2, 11))
    np.testing.assert_allclose(res.Qw, np.linspace(0, 0.4, 11))
    assert np.all(res.P == om.HEAVY.P) and res.axis == "Pw"
    assert res.feasible.all()
    with pytest.raises(ValueError, match="n >= 2"):
        wind_ramp(om.LIGHT, n=1)
    with pytest.raises(ValueError, match="must rise"):
        wind_ramp(om.LIGHT, Pw0=1.0)


def test_sweep_subsets_of_inputs_and_outputs():
    res = sweep(P0, om.LIGHT, Pw=[0.3, 0.6], inputs=["M2", "Pw"], outputs=["delta"])
    assert res.inputs == ("M2", "Pw") and res.outputs == ("delta",)
    assert res.controllability.shape == (2, 2) and res.residues.shape == (2, 1, 2)
    with pytest.raises(ValueError, match="unknown input"):
        sweep(P0, om.LIGHT, Pw=[0.3], inputs=["M3"])
    with pytest.raises(ValueError, match="unknown output"):
        sweep(P0, om.LIGHT, Pw=[0.3], outputs=["Vq"])


@pytest.mark.parametrize("ranges, needle", [
    (dict(Pw=[]), "empty"),
    (dict(P=np.array([])), "empty"),
    (dict(Pw=[0.9, 0.5, 0.1]), "reversed"),
    (dict(Pw=[0.1, float("nan"), 0.3]), "non-finite.*index 1"),
    (dict(P=[0.1, float("inf")]), "non-finite"),
    (dict(Pw=[0.1, 0.5, 0.3, 0.7]), "not monotone.*index 2"),
    (dict(Pw=[0.1, 0.1, 0.3]), "repeats"),
    (dict(Pw=[[0.1, 0.2]]), "1-D"),
    (dict(Pw=["a", "b"]), "numbers"),
    (dict(Pw=[0.1, 0.2], Qw=[0.0]), "same length"),
    (dict(Pw=[0.1, 0.2, 0.3], Qw=[0.0, 0.2, 0.1]), "Qw are not monotone"),
    (dict(Pw=[0.1, 0.2], P=[0.1, 0.2]), "not both"),
    (dict(), "nothing to sweep"),
    (dict(Qw=[0.3, 0.1]), "reversed"),
])
def test_bad_sweep_ranges_raise_a_clear_error(ranges, needle):
    with pytest.raises(ValueError, match=needle):
        sweep(P0, om.LIGHT, **ranges)


def test_a_companion_qw_may_fall_or_stay_constant():
    fall = sweep(P0, om.LIGHT, Pw=[0.2, 0.4, 0.6], Qw=[0.2, 0.1, 0.0])
    flat = sweep(P0, om.LIGHT, Pw=[0.2, 0.4, 0.6], Qw=[0.1, 0.1, 0.1])
    assert fall.feasible.all() and flat.feasible.all()
    np.testing.assert_array_equal(fall.Qw, [0.2, 0.1, 0.0])


def test_a_single_point_sweep_works():
    res = sweep(P0, om.LIGHT, Pw=[0.9])
    _, modes, meas = analyse(om.LIGHT)
    assert res.em[0] == pytest.approx(modes.em)
    np.testing.assert_allclose(res.controllability[0], meas.controllability, rtol=1e-8, atol=1e-10)
