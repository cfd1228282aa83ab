"""The batched eigen kernel (owpp_model.analysis.eigen) against per-matrix numpy written here.

The references below are deliberately naive: one matrix at a time, plain
``np.linalg`` calls, the definitions as the docstrings state them. The kernel
must agree with them on random stacks and on the model's own state matrices.
"""

from __future__ import annotations

import numpy as np
import pytest

import owpp_model as om
from owpp_model.analysis import eigen as E
from owpp_model.model.variables import I_DELTA, I_OMEGA

P0 = om.SystemParams()
TOL = 1e-12


def reference_modes(A: np.ndarray, kd: int, kw: int) -> dict:
    """One matrix: sorted eigenvalues, V, W = V^-1, participation, EM index, ζ."""
    lam, V = np.linalg.eig(A)
    order = sorted(range(len(lam)), key=lambda k: (-lam[k].imag, lam[k].real))
    lam, V = lam[order], V[:, order]
    W = np.linalg.inv(V)
    P = np.array([[abs(V[i, k] * W[k, i]) for k in range(len(lam))] for i in range(len(lam))])
    P = P / P.sum(axis=0)
    best, em = -1.0, None
    for k in range(len(lam)):
        if lam[k].imag >= -1e-12 and P[kd, k] + P[kw, k] > best:
            best, em = P[kd, k] + P[kw, k], k
    zeta = np.array([-z.real / abs(z) if z != 0 else 0.0 for z in lam])
    return {"lam": lam, "V": V, "W": W, "P": P, "em": em, "zeta": zeta}


def reference_measures(lam: complex, v: np.ndarray, w: np.ndarray, A: np.ndarray,
                       B: np.ndarray, C: np.ndarray) -> dict:
    """One mode of one matrix, input by input and output by output."""
    n = A.shape[0]
    L = lam * np.eye(n) - A
    ctrl = [np.linalg.svd(np.column_stack([L, b]), compute_uv=False)[-1] for b in B.T]
    obs = [np.linalg.svd(np.vstack([L, c]), compute_uv=False)[-1] for c in C]
    cg = [abs(w @ b) / (np.linalg.norm(w) * np.linalg.norm(b)) if np.any(b) else 0.0 for b in B.T]
    og = [abs(c @ v) / (np.linalg.norm(c) * np.linalg.norm(v)) if np.any(c) else 0.0 for c in C]
    R = np.array([[(c @ v) * (w @ b) / (w @ v) for b in B.T] for c in C])
    return {"controllability": ctrl, "observability": obs, "ctrl_geom": cg, "obs_geom": og,
            "residues": R}


def random_stack(seed: int, K: int = 6, n: int = 5, m: int = 3, p: int = 4):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(K, n, n))
    B = rng.normal(size=(K, n, m))
    B[:, :, 0] = 0.0                                  # a column that cannot act
    C = rng.normal(size=(K, p, n))
    return A, B, C


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_batched_kernel_equals_the_per_matrix_computation(seed):
    A, B, C = random_stack(seed)
    modes = E.eigen(A)
    assert modes.eigenvalues.shape == (6, 5) and not modes.defective.any()
    em = E.em_index(modes.eigenvalues, modes.participation, 0, 1)
    ar = np.arange(len(A))
    lam = modes.eigenvalues[ar, em]
    meas = E.mode_measures(lam, modes.right[ar, :, em], modes.left[ar, em, :], A, B, C)
    zeta = E.damping_ratio(modes.eigenvalues)
    for k in range(len(A)):
        ref = reference_modes(A[k], 0, 1)
        np.testing.assert_allclose(modes.eigenvalues[k], ref["lam"], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(modes.right[k], ref["V"], rtol=TOL, atol=TOL)
        np.testing.assert_allclose(modes.left[k], ref["W"], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(modes.participation[k], ref["P"], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(zeta[k], ref["zeta"], rtol=TOL, atol=TOL)
        assert em[k] == ref["em"]
        v, w = ref["V"][:, ref["em"]], ref["W"][ref["em"]]
        want = reference_measures(ref["lam"][ref["em"]], v, w, A[k], B[k], C[k])
        for name, value in want.items():
            np.testing.assert_allclose(getattr(meas, name)[k], value, rtol=1e-10, atol=1e-12,
                                       err_msg=name)
        assert meas.controllability[k, 0] < 1e-12 and meas.ctrl_geom[k, 0] == 0.0


def test_one_matrix_and_a_stack_give_the_same_numbers():
    A, B, C = random_stack(7, K=3)
    stack = E.eigen(A)
    for k in range(3):
        one = E.eigen(A[k])
        assert one.defective.shape == () and not one.defective
        for name in ("eigenvalues", "right", "left", "participation"):
            np.testing.assert_allclose(getattr(one, name), getattr(stack, name)[k], rtol=TOL, atol=TOL)


@pytest.mark.parametrize("cond", [om.LIGHT, om.HEAVY], ids=["light", "heavy"])
def test_kernel_on_the_model_matches_the_reference_and_modal_analysis(cond):
    lin = om.linearize(om.solve_operating_point(P0, cond))
    ref = reference_modes(lin.A, I_DELTA, I_OMEGA)
    m = om.modal_analysis(lin)
    assert m.em_index == ref["em"]
    np.testing.assert_allclose(m.eigenvalues, ref["lam"], rtol=TOL, atol=TOL)
    np.testing.assert_allclose(m.damping, ref["zeta"], rtol=TOL, atol=TOL)
    meas = om.pbh_measures(lin, m.em, m)
    ii = [lin.input_index(i) for i in meas.inputs]
    want = reference_measures(m.em, ref["V"][:, ref["em"]], ref["W"][ref["em"]], lin.A,
                              lin.B[:, ii], lin.C)
    scale = np.linalg.norm(lin.A, 2)
    for name, value in want.items():
        np.testing.assert_allclose(getattr(meas, name), value, rtol=1e-9, atol=1e-13 * scale,
                                   err_msg=name)


def test_em_mode_agrees_with_modal_analysis_and_sees_through_extra_states():
    lin = om.linearize(om.solve_operating_point(P0, om.LIGHT))
    m = om.modal_analysis(lin)
    em, ev = E.em_mode(lin.A, I_DELTA, I_OMEGA)
    assert em == m.em
    np.testing.assert_array_equal(ev, m.eigenvalues)
    # A fast, lightly damped extra oscillator driven by the plant (like a controller's
    # states): it has the largest Im λ but no δ/ω participation, so it is not the EM mode.
    n = lin.A.shape[0]
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = lin.A
    A[n:, n:] = [[-0.1, 40.0], [-40.0, -0.1]]
    A[n, I_DELTA] = 1.0
    em2, ev2 = E.em_mode(A, I_DELTA, I_OMEGA)
    assert em2 == pytest.approx(m.em, rel=1e-12)
    assert len(ev2) == n + 2 and ev2[0].imag == pytest.approx(40.0, rel=1e-3)


def test_damping_ratio_definition_at_zero_nan_and_real_poles():
    lam = np.array([0.0, -2.0, 3.0, -1 + 1j, complex(np.nan, np.nan), 1j])
    np.testing.assert_array_equal(E.damping_ratio(lam)[[0, 1, 2, 5]], [0.0, 1.0, -1.0, -0.0])
    assert E.damping_ratio(lam)[3] == pytest.approx(1 / np.sqrt(2))
    assert np.isnan(E.damping_ratio(lam)[4])
    assert float(E.damping_ratio(0j)) == 0.0 and E.damping_ratio(-1 + 0j).shape == ()
    assert E.frequency_hz(2j * np.pi) == pytest.approx(1.0)
    # rounding at the origin is the origin; anything larger keeps its sign
    np.testing.assert_array_equal(E.damping_ratio(np.array([6e-17, -6e-17, 1e-11j, 1e-6, -1e-6])),
                                  [0.0, 0.0, 0.0, -1.0, 1.0])


def test_a_zero_power_dc_link_is_a_pole_at_the_origin_not_an_unstable_one():
    """At Pw = P = 0 the DC link carries no power: its eigenvalue is at the origin to rounding
    (|λ| ~ 1e-16) and the smallest damping ratio is the EM mode's, about 0, not -1."""
    op = om.solve_operating_point(om.SystemParams(), om.OperatingConditions(P=0.0, Vt=1.0, Pw=0.0,
                                                                            Qw=0.4))
    lam = np.linalg.eigvals(om.linearize(op).A)
    assert np.min(np.abs(lam)) < 1e-12
    assert abs(float(np.min(E.damping_ratio(lam)))) < 1e-9


def test_defective_and_non_finite_matrices():
    jordan = np.array([[-1.0, 1.0], [0.0, -1.0]])
    stack = np.stack([jordan, np.diag([-1.0, -2.0])])
    modes = E.eigen(stack)
    assert modes.defective.tolist() == [True, False]
    assert np.all(np.isnan(modes.participation[0])) and np.all(np.isfinite(modes.participation[1]))
    with pytest.raises(E.ModalAnalysisError, match="defective"):
        E.eigen(jordan, strict=True)
    with pytest.raises(ValueError, match="defective"):
        E.em_mode(jordan, 0, 1)
    with pytest.raises(E.ModalAnalysisError, match="NaN or inf"):
        E.eigen(np.array([[np.nan, 0.0], [0.0, 1.0]]))


def test_residues_do_not_depend_on_the_eigenvector_scaling():
    A, B, C = random_stack(11, K=1)
    modes = E.eigen(A[0])
    k = 0
    v, w = modes.right[:, k], modes.left[k]
    base = E.mode_measures(modes.eigenvalues[k], v, w, A[0], B[0], C[0])
    scaled = E.mode_measures(modes.eigenvalues[k], (2 - 3j) * v, 1e3j * w, A[0], B[0], C[0])
    for name in base._fields:
        np.testing.assert_allclose(getattr(scaled, name), getattr(base, name), rtol=1e-12, atol=1e-14)


def test_a_sweep_marks_a_defective_point_and_keeps_the_others(monkeypatch):
    import importlib

    sweep_module = importlib.import_module("owpp_model.analysis.sweep")   # om.sweep is the function

    pw = np.linspace(0.2, 0.8, 4)
    ref = om.sweep(P0, om.LIGHT, Pw=pw)
    real = sweep_module._state_space

    def with_a_jordan_block(*args):
        A, B, C = real(*args)
        A = A.copy()
        A[1] = -np.eye(5) + np.eye(5, k=1)             # one eigenvalue -1 of multiplicity 5
        return A, B, C

    monkeypatch.setattr(sweep_module, "_state_space", with_a_jordan_block)
    res = om.sweep(P0, om.LIGHT, Pw=pw)
    assert res.feasible.tolist() == [True, False, True, True]
    assert res.errors[1] == E.DEFECTIVE_MESSAGE
    assert np.isnan(res.em[1]) and np.isnan(res.em_damping[1]) and np.all(np.isnan(res.residues[1]))
    for k in (0, 2, 3):
        assert res.em[k] == ref.em[k]
        np.testing.assert_array_equal(res.residues[k], ref.residues[k])
