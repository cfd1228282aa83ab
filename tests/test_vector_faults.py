"""Vector control through its faults (issue 21 item 8, issue 23): the converter voltage limit,
the DC chopper, the wind farm's fault ride-through, the offshore collapse status, and a fuzz
over fault location x duration x operating point x DC link x converter model in which every
run ends with a documented status (docs/model.md, "Fault ride-through")."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

import owpp_model as om
from owpp_model.model.equilibrium import InfeasibleOperatingPointError
from owpp_model.model.network_parts import OFFSHORE_COLLAPSE, OffshoreVoltageCollapseError, offshore
from owpp_model.model.params import DC_LINK_PRESETS
from owpp_model.model.vector_control import clamp_modulation, limit_modulation, network
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.nonlinear import DC_COLLAPSE, dc_protection_time_constant, substeps

STATUSES = {"ok", "pole_slip", "diverged", OFFSHORE_COLLAPSE, DC_COLLAPSE}
"""Every status a nonlinear run without a controller may end with (docs/model.md, section 5)."""
BASE = om.SystemParams(Cdc=DC_LINK_PRESETS["base admittance"])
VECTOR = om.ModelOptions(converter_control="vector")
BARE = om.VectorControl(modulation_limit=False, P_chopper=0.0, frt=False)
"""Vector control without its fault ride-through: what the project had before."""


def _light(params: om.SystemParams = BASE, vector: om.VectorControl | None = None,
           **opts: object) -> om.OperatingPoint:
    o = dataclasses.replace(VECTOR, vector=vector, **opts)
    return om.solve_operating_point(params, om.LIGHT, o)


@pytest.fixture(scope="module")
def pcc_run() -> tuple[om.OperatingPoint, om.SimResult]:
    op = _light()
    return op, om.simulate(op, S.fault("pcc", 5.0, t=1.0, t_end=3.0))


def test_a_pcc_fault_at_light_with_the_base_admittance_finishes_inside_the_limits(pcc_run) -> None:
    """The issue's "done when": 5 cycles at the PCC, light point, Cdc = 1/ω0."""
    op, res = pcc_run
    vc = om.VectorControl()
    y = res.y
    assert res.status == "ok", res.message
    assert y["Vdc"].max() < vc.chopper_full * BASE.Vdc_ref             # 2.32 < 2.4 pu
    assert y["Vdc"].max() > vc.chopper_on * BASE.Vdc_ref               # the chopper did act
    on = y["fault"] > 0
    assert y["chopper"][on].max() > 0.5 and y["chopper"][~on][:50].max() == 0.0
    assert np.all(y["M2"] <= BASE.M_max * (1.0 + 1e-9))                # the converter voltage
    assert y["M2_limit"].max() == 1.0 and y["M2_limit"][:90].max() == 0.0   # limit: recorded


def test_without_its_ride_through_the_same_fault_drives_vdc_up_and_ends_named() -> None:
    """The model before: Vdc rises to ~9 pu in the fault, the DC link then collapses on
    clearing; now a named status with its sentence, not ``ValueError: math domain error``."""
    res = om.simulate(_light(vector=BARE), S.fault("pcc", 5.0, t=1.0, t_end=3.0))
    assert res.status == OFFSHORE_COLLAPSE
    assert "offshore voltage collapse" in res.message and "t = 1.1" in res.message
    assert res.y["Vdc"].max() > 4.0 * BASE.Vdc_ref
    assert res.y["M2"].max() > 1.2 * BASE.M_max
    assert all(np.all(np.isfinite(v)) for v in res.y.values())


def test_chopper_and_ride_through_follow_their_characteristics(pcc_run) -> None:
    """chopper = d Vdc² / R_ch with the duty linear over 1.1–1.2 Vdc_ref and R_ch sized for
    1.5 pu at 1.2 Vdc_ref; the farm's power falls linearly over 1.15–1.3 Vdc_ref."""
    op, res = pcc_run
    y, Vr = res.y, BASE.Vdc_ref
    duty = np.clip((y["Vdc"] / Vr - 1.1) / 0.1, 0.0, 1.0)
    R_ch = (1.2 * Vr) ** 2 / 1.5
    assert np.allclose(y["chopper"], duty * y["Vdc"] ** 2 / R_ch, rtol=1e-12, atol=1e-14)
    frt = 1.0 - np.clip((y["Vdc"] / Vr - 1.15) / 0.15, 0.0, 1.0)
    assert np.allclose(y["P_frt"], op.u["Pw"] * frt, rtol=1e-12, atol=1e-14)
    assert y["P_frt"].min() < op.u["Pw"] - 0.05                       # it did reduce the farm
    # in the fault the inverter delivers nothing: the chopper burns what the farm sends
    k = np.nonzero(y["fault"] > 0)[0][-1]
    assert abs(y["Phvdc"][k]) < 1e-9 and abs(y["chopper"][k] - y["P_frt"][k]) < 0.01


def test_the_modulation_limit_keeps_the_converter_voltage_where_the_current_loop_leaves_it() -> None:
    """With the limit the recorded M2 never passes M_max; without it the same fault needs
    40 % more (the inverter's current limit on in both, so that both runs finish)."""
    sc = S.fault("pcc", 5.0, t=1.0, t_end=2.0)
    on = om.simulate(_light(om.SystemParams(), I_max=1.5), sc)
    off = om.simulate(_light(om.SystemParams(), dataclasses.replace(om.VectorControl(),
                                                                       modulation_limit=False),
                             I_max=1.5), sc)
    assert on.status == off.status == "ok"
    assert on.y["M2"].max() <= om.SystemParams().M_max * (1.0 + 1e-9) < off.y["M2"].max() / 1.4
    assert on.y["M2_limit"].max() == 1.0 and off.y["M2_limit"].max() == 0.0


def test_limit_modulation_scales_the_needed_converter_voltage_onto_its_circle() -> None:
    p = om.SystemParams()
    vd, vq, Vdc = 0.97, -0.08, 1.9
    V2 = 0.5 * p.M_max * Vdc
    inside = (0.5, 0.3)
    assert limit_modulation(*inside, vd, vq, Vdc, p) == (*inside, False)
    i_d, i_q, hit = limit_modulation(1.2, 2.5, vd, vq, Vdc, p)
    v2 = complex(vd + p.X2 * i_q, vq + p.X2 * i_d)
    v2_ref = complex(vd + p.X2 * 2.5, vq + p.X2 * 1.2)
    assert hit and abs(abs(v2) - V2) < 1e-12
    assert abs(np.angle(v2 / v2_ref)) < 1e-12                          # its angle kept
    arr = limit_modulation(np.array([0.5, 1.2]), np.array([0.3, 2.5]), vd, vq, Vdc, p, np)
    assert arr[0].tolist() == [0.5, i_d] and arr[1].tolist() == [0.3, i_q]
    assert arr[2].tolist() == [False, True]


def test_clamp_modulation_puts_the_current_on_the_converter_voltage_limit() -> None:
    """The network is affine in the current: after the clamp the converter voltage the
    current needs is exactly on its circle, with its angle kept; a state inside is kept."""
    op = _light(om.SystemParams())
    p, o = op.params, op.options
    x0, u = tuple(op.x0), tuple(op.u0)
    assert clamp_modulation(x0, u, p, o) is x0
    x = list(x0)
    x[8] += 1.5                                 # 1.5 pu more reactive current than it can have

    def v2(state: tuple) -> complex:
        n = network(state[0], state[2], state[4], state[5], state[7], state[8], u[0], u[4], u[5],
                    p, o)
        return complex(n["vd"] + p.X2 * state[8], n["vq"] + p.X2 * state[7])

    xc = clamp_modulation(tuple(x), u, p, o)
    V2 = 0.5 * p.M_max * x0[4]
    assert abs(v2(tuple(x))) > 1.2 * V2
    assert abs(abs(v2(xc)) - V2) < 1e-12 and abs(np.angle(v2(xc) / v2(tuple(x)))) < 1e-12
    assert xc[:7] == tuple(x)[:7] and xc[9:] == tuple(x)[9:]          # only the current moves


def test_the_dc_protection_sets_the_sub_step_with_the_base_admittance_only() -> None:
    """τ = Cdc V_on / (1.5 G): 0.34 ms with Cdc = 1/ω0, 0.11 s with the paper's 1 s (the
    docstring's numbers); the sub-step is 2 τ where that is below T_i."""
    tau_b = dc_protection_time_constant(BASE, VECTOR)
    tau_p = dc_protection_time_constant(om.SystemParams(), VECTOR)
    assert f"{tau_b * 1e3:.2f}" == "0.34" and f"{tau_p:.2f}" == "0.11"
    assert substeps(VECTOR, BASE) == 2.0 * tau_b
    assert substeps(VECTOR, om.SystemParams()) == om.VectorControl().T_i
    assert dc_protection_time_constant(BASE, dataclasses.replace(VECTOR, vector=BARE)) == math.inf


@pytest.mark.parametrize("Vt", [1.0, 0.9])
def test_the_issue_23_point_ends_with_an_offshore_collapse_not_a_crash(Vt: float) -> None:
    """``?pw=0&qw=-0.6&p=0&ctrl=none``: the open-loop DC link drifts down (no power enters
    it at Pw = 0) until the rectifier's voltage 0.5 M1 Vdc can no longer carry the farm's
    −0.6 pu of reactive power through X1: the nose of the offshore P-V curve."""
    p = om.SystemParams()
    op = om.solve_operating_point(p, om.OperatingConditions(P=0.0, Vt=Vt, Pw=0.0, Qw=-0.6))
    res = om.simulate(op, S.paper_nonlinear_heavy())
    assert res.status == OFFSHORE_COLLAPSE and res.message.startswith("offshore voltage collapse")
    assert all(np.all(np.isfinite(v)) for v in res.y.values())
    a1 = 0.5 * op.u["M1"] * res.y["Vdc"]
    need = math.sqrt(2.0 * p.X1 * (math.hypot(0.0, -0.6) + 0.6))       # 0.657 pu
    assert np.all(a1 >= need) and a1[-1] < need * 1.01                 # it ends at the nose
    assert res.y["Vdc"][-1] < 0.7 * p.Vdc_ref
    with pytest.raises(OffshoreVoltageCollapseError, match="needs at least 0.6573 pu"):
        offshore(op.u["M1"], 0.99 * need / (0.5 * op.u["M1"]), 0.0, -0.6, p, op.options)


def _same(a: om.SimResult, b: om.SimResult) -> None:
    assert (a.status, a.message) == (b.status, b.message)
    assert a.t.shape == b.t.shape and np.array_equal(a.t, b.t)
    for k in a.y:
        assert np.array_equal(a.y[k], b.y[k]), k


def test_batched_runs_end_as_the_single_runs_bit_for_bit() -> None:
    """The collapse, the chopper, the ride-through and the modulation limit in the batched
    simulator: the same statuses, sentences and samples as ``simulate``."""
    ol = om.solve_operating_point(om.SystemParams(), om.OperatingConditions(P=0.0, Pw=0.0, Qw=-0.6))
    ol_runs = [(ol, S.paper_nonlinear_heavy(t_end=12.0)),
               (om.solve_operating_point(om.SystemParams(), om.LIGHT), S.paper_nonlinear_heavy(t_end=12.0))]
    low = om.solve_operating_point(BASE, om.OperatingConditions(P=0.4, Pw=0.0, Qw=-0.6), VECTOR)
    heavy = om.solve_operating_point(BASE, om.HEAVY, VECTOR)
    light = _light()
    ll = om.design_lead_lag(om.linearize(light), "Vdc_sup", "omega", zeta=0.1)
    vec_runs = [(light, S.fault("pcc", 5.0, t=0.2, t_end=1.5), None),
                (low, S.fault("infinite_bus", 12.0, t=0.2, t_end=1.5), None),
                (heavy, S.fault("infinite_bus", 5.0, t=0.2, t_end=1.5), ll),
                (light, S.fault("pcc", 12.0, t=0.2, t_end=1.5), ll)]
    for runs in ([(op, sc, None) for op, sc in ol_runs], vec_runs):
        res = om.simulate_batch(*zip(*runs, strict=True))
        for k, (op, sc, c) in enumerate(runs):
            _same(om.simulate(op, sc, c), res.run(k))
        if runs is vec_runs:
            assert OFFSHORE_COLLAPSE in res.status and "ok" in res.status
        else:
            assert res.status[0] == OFFSHORE_COLLAPSE != res.status[1]     # the other goes on


GRID = [om.OperatingConditions(P=P, Vt=Vt, Pw=Pw, Qw=Qw) for Pw, Qw, P, Vt in
        itertools.product((0.0, 0.9, 1.6), (-0.6, 0.8), (0.0, 1.5), (0.9, 1.1))] + [om.LIGHT, om.HEAVY]
"""Corners of the dashboard's ranges (Pw 0–1.6, Qw −0.6–0.8, P 0–1.5, Vt 0.9–1.1, the
infeasible ones skipped) and the Table 1 points."""
MODELS = {"rotor frame": om.ModelOptions(), "network frame": om.ModelOptions(converter_frame="network"),
          "vector": VECTOR, "vector, I_max": dataclasses.replace(VECTOR, I_max=1.5)}


@pytest.mark.parametrize("dc_link", list(DC_LINK_PRESETS))
@pytest.mark.parametrize("model", list(MODELS))
def test_fuzz_every_fault_at_every_feasible_corner_ends_with_a_documented_status(
        model: str, dc_link: str) -> None:
    """Location x duration (1 and 12 cycles) x operating point: no exception, every status
    documented; a few runs also alone through ``simulate`` (the same status)."""
    p = om.SystemParams(Cdc=DC_LINK_PRESETS[dc_link])
    ops = []
    for cond in GRID:
        try:
            ops.append(om.solve_operating_point(p, cond, MODELS[model]))
        except InfeasibleOperatingPointError:
            continue
    assert len(ops) >= 8
    scs = [S.Scenario((S.Fault(0.2, loc, cyc),), t_end=1.5, name=f"{loc} {cyc:g}")
           for loc in om.FAULTS for cyc in (1.0, 12.0)]
    runs = [(op, sc) for op in ops for sc in scs]
    res = om.simulate_batch(*zip(*runs, strict=True), metrics=False, signals=["delta", "Vdc"])
    assert set(res.status) <= STATUSES, set(res.status) - STATUSES
    for k in range(0, len(runs), 23):
        one = om.simulate(*runs[k])
        assert (one.status, one.message) == (res.status[k], res.message[k])


def test_the_ride_through_is_in_the_metrics_of_single_and_batched_runs(pcc_run) -> None:
    """``time_at_modulation_limit_s`` and ``peak_chopper``, also when a batch records only a
    few signals (what the metrics read is recorded with them)."""
    op, res = pcc_run
    dt = np.diff(res.t, append=res.t[-1])
    assert res.metrics["time_at_modulation_limit_s"] == pytest.approx(
        float(np.sum(dt[res.y["M2_limit"] != 0.0])), abs=1e-12)
    assert res.metrics["time_at_modulation_limit_s"] > 0.1
    assert res.metrics["peak_chopper"] == res.y["chopper"].max() > 0.5
    lim = dataclasses.replace(VECTOR, I_max=1.5)
    ops = [op, om.solve_operating_point(BASE, om.LIGHT, lim)]
    sc = S.fault("pcc", 5.0, t=1.0, t_end=3.0)
    for o_op in ops:
        one = res if o_op is op else om.simulate(o_op, sc)
        few = om.simulate_batch([o_op], [sc], signals=["Vdc"])
        assert few.metrics[0] == one.metrics
    open_loop = om.solve_operating_point(om.SystemParams(), om.LIGHT)
    assert "time_at_modulation_limit_s" not in om.simulate(open_loop, sc).metrics


def test_a_vector_batch_whose_every_run_stops_at_once_ends_cleanly() -> None:
    """Every run stopped at a sample (here: each controller's first command not finite) left
    the vector model's sub-stepping an empty batch (``max`` of nothing: a ValueError)."""
    op = om.solve_operating_point(om.SystemParams(), om.LIGHT, VECTOR)
    ll = om.design_lead_lag(om.linearize(op), "Vdc_sup", "omega", zeta=0.1)
    broken = dataclasses.replace(ll, design={})
    broken._Dd = math.nan
    res = om.simulate_batch([op, op], [S.step_Pm(t_end=1.0)] * 2, [broken, broken])
    assert res.status == ["controller_fault"] * 2
    assert res.message[0] == om.simulate(op, S.step_Pm(t_end=1.0), broken).message


def test_the_dashboards_run_at_the_issue_23_point_ends_with_the_named_status() -> None:
    """``?pw=0&qw=-0.6&p=0&ctrl=none`` on the dashboard: its default disturbance (the paper's
    ΔPm step and 7-cycle fault) ends with the collapse's sentence, not "failed unexpectedly"."""
    from owpp_dash.pipeline import analysis as pa
    from owpp_dash.pipeline import runs as pr
    for Vt in (1.0, 0.9):
        a = pa.analyse(pa.DashInputs(Pw=0.0, Qw=-0.6, P=0.0, Vt=Vt))
        assert isinstance(a, pa.Analysis)
        res = pr.run_simulation(a, pr.DisturbanceSpec(), None)
        assert res.status == OFFSHORE_COLLAPSE, res.message
        assert res.message.startswith("offshore voltage collapse")


def test_a_dc_link_through_zero_ends_the_run_named_in_both_simulators() -> None:
    """Pw = 0, Qw = 0.1 (no offshore collapse possible), a long infinite-bus fault: the small
    link empties after clearing; the run stops at the first state with Vdc <= 0 (it used to
    go on with a negative DC voltage)."""
    op = om.solve_operating_point(BASE, om.OperatingConditions(P=0.4, Vt=0.9, Pw=0.0, Qw=0.1),
                                  VECTOR)
    sc = S.Scenario((S.Fault(0.2, "infinite_bus", 12.0),), t_end=1.0)
    one = om.simulate(op, sc)
    assert one.status == DC_COLLAPSE and one.message.startswith("DC voltage collapse")
    assert np.all(one.y["Vdc"] > 0.0) and one.t[-1] < 0.5
    light = om.solve_operating_point(BASE, om.LIGHT, VECTOR)
    res = om.simulate_batch([op, light], [sc, sc])
    _same(one, res.run(0))
    _same(om.simulate(light, sc), res.run(1))
    assert res.status[1] != DC_COLLAPSE                                  # the other goes on
