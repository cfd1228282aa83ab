"""docs/model.md's numbers on the vector control: the loops' table and time constants, the
damping inputs' residues, the fault ride-through's and the offshore collapse's figures, each
recomputed from the model."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.analysis.control_loops import LOOP_STATES, loop_modes, loop_table
from owpp_model.model.params import DC_LINK_PRESETS
from owpp_model.simulation import scenarios as S
from owpp_model.simulation.nonlinear import dc_protection_time_constant, substeps

DOC = Path(__file__).resolve().parents[1] / "docs" / "model.md"
TEXT = " ".join(DOC.read_text(encoding="utf-8").split())
VECTOR = om.ModelOptions(converter_control="vector")
BASE = om.SystemParams(Cdc=DC_LINK_PRESETS["base admittance"])


def _has(phrase: str) -> None:
    assert " ".join(phrase.split()) in TEXT, phrase


def test_the_loops_table_is_the_models() -> None:
    cols, rows = marked_table(DOC.read_text(encoding="utf-8"), "<!-- vector:loops -->")
    mcols, mrows = loop_table()
    assert tuple(cols) == mcols and [tuple(r) for r in rows] == mrows


def test_each_loop_is_found_where_its_states_dominate() -> None:
    """The loop's states carry most of its eigenvalue's participation, and the current loops
    sit near their tuning (-1/T_i = -200 1/s)."""
    modes = loop_modes(om.linearize(om.solve_operating_point(om.SystemParams(), om.LIGHT, VECTOR)))
    assert list(modes) == list(LOOP_STATES)
    assert all(m.participation > 0.7 for m in modes.values())
    assert len({m.eigenvalue for m in modes.values()}) == len(modes)     # five distinct modes
    for loop in ("active current", "reactive current"):
        assert 150 < -modes[loop].eigenvalue.real < 260
    with pytest.raises(ValueError, match="vector control"):
        loop_modes(om.linearize(om.solve_operating_point(om.SystemParams(), om.LIGHT)))


def test_the_ac_voltage_loop_sentence() -> None:
    p = om.SystemParams()
    with_avr = loop_modes(om.linearize(om.solve_operating_point(p, om.LIGHT, VECTOR)))
    no_avr = loop_modes(om.linearize(om.solve_operating_point(dataclasses.replace(p, KA=0.0),
                                                              om.LIGHT, VECTOR)))
    tau, tau0 = with_avr["AC voltage"].time_constant, no_avr["AC voltage"].time_constant
    x_sc = p.X3 * (p.Xt + p.Xd_prime) / (p.X3 + p.Xt + p.Xd_prime)
    x2 = round(x_sc, 2)
    _has(f"X3 ∥ (Xt + X'd) = {x2:.2f} pu would give 1/(30 × {x2:.2f}) ≈ {1.0 / (30.0 * x2):.2f} s")
    _has(f"**{tau:.2f} s at light, {tau0:.2f} s without the AVR**")
    assert tau > 2.0 * 1.0 / (30.0 * x_sc) and tau0 < tau                 # slower with the AVR


def _residues(cdc: str) -> dict[str, float]:
    p = om.SystemParams(Cdc=DC_LINK_PRESETS[cdc])
    lin = om.linearize(om.solve_operating_point(p, om.LIGHT, VECTOR))
    meas = om.pbh_measures(lin, om.modal_analysis(lin).em)
    jw = meas.outputs.index("omega")
    out = {i: float(abs(meas.residues[jw, k])) for k, i in enumerate(meas.inputs)}
    out.update({f"ctrl {i}": float(v) for i, v in zip(meas.inputs, meas.controllability,
                                                       strict=True)})
    return out


def test_the_residue_table_and_the_damping_inputs_paragraph() -> None:
    cols, rows = marked_table(DOC.read_text(encoding="utf-8"), "<!-- vector:residues -->")
    assert cols == ["DC link (Cdc)", "Vdc_sup", "Pw", "id_sup"]
    for row in rows:
        r = _residues(row[0])
        assert row[1:] == [f"{r[i]:.4f}" for i in ("Vdc_sup", "Pw", "id_sup")]
    paper, base = _residues("paper"), _residues("base admittance")
    assert paper["Vdc_sup"] > 5 * paper["Pw"] > 100 * paper["id_sup"]     # the ranking stated
    assert base["Vdc_sup"] < base["id_sup"] < base["Pw"]
    _has(f"(PBH σ_min {paper['ctrl Vdc_sup']:.3f} against Pw's {paper['ctrl Pw']:.3f})")
    _has(f"limited to ±0.05 Vdc_ref = ±{0.05 * om.SystemParams().Vdc_ref:.1f} pu")
    lo, hi = om.actuator_range(om.solve_operating_point(om.SystemParams(), om.LIGHT, VECTOR),
                               "Vdc_sup")
    assert (lo, hi) == (-0.1, 0.1)


def test_the_fault_ride_through_numbers() -> None:
    vc = om.VectorControl()
    op = om.solve_operating_point(BASE, om.LIGHT, VECTOR)
    res = om.simulate(op, S.fault("pcc", 5.0, t=1.0, t_end=3.0))
    y = res.y
    assert res.status == "ok"
    on = y["fault"] > 0
    _has(f"Vdc peaks at **{y['Vdc'].max():.2f} pu ({y['Vdc'].max() / BASE.Vdc_ref:.2f} Vdc_ref)**, "
         f"below the chopper's full-power voltage {vc.chopper_full * BASE.Vdc_ref:.1f} pu; in the "
         f"fault the chopper burns {y['chopper'][on].max():.2f} pu, the farm has cut its power "
         f"to {y['P_frt'][on].min():.2f} pu")
    bare = dataclasses.replace(VECTOR, vector=om.VectorControl(
        modulation_limit=False, P_chopper=0.0, frt=False))
    old = om.simulate(om.solve_operating_point(BASE, om.LIGHT, bare),
                      S.fault("pcc", 5.0, t=1.0, t_end=3.0))
    _has(f"a 5-cycle PCC fault drove Vdc to {old.y['Vdc'].max():.1f} pu, the current the outer "
         f"loops asked for after clearing needed M2 up to {old.y['M2'].max():.1f} against "
         f"M_max = {BASE.M_max:.3f}")
    assert old.status == "offshore_voltage_collapse"
    R_ch = (vc.chopper_full * BASE.Vdc_ref) ** 2 / vc.P_chopper
    assert f"{R_ch:.2f}" == "3.84"                                          # (2.4 pu)^2 / 1.5


def test_the_sub_step_numbers() -> None:
    tau_b = dc_protection_time_constant(BASE, VECTOR)
    tau_p = dc_protection_time_constant(om.SystemParams(), VECTOR)
    _has(f"**{tau_b * 1e3:.2f} ms** with the base-admittance Cdc ({tau_p:.2f} s with the paper's)")
    n_b = math.ceil(0.01 / substeps(VECTOR, BASE) - 1e-9)
    n_p = math.ceil(0.01 / substeps(VECTOR, om.SystemParams()) - 1e-9)
    _has(f"{n_b} sub-steps per 10 ms step with the base admittance, the same {n_p} as before "
         "with the paper's Cdc")


def test_the_offshore_collapse_numbers() -> None:
    p = om.SystemParams()
    need = math.sqrt(2.0 * p.X1 * (math.hypot(0.0, -0.6) + 0.6))
    _has(f"(Pw = 0, Qw = −0.6 pu: `|Vr| ≥ {need:.3f} pu`)")
    op = om.solve_operating_point(p, om.OperatingConditions(P=0.0, Pw=0.0, Qw=-0.6))
    res = om.simulate(op, S.step_Pm(0.05, t_end=10.0))
    assert res.status == "offshore_voltage_collapse"
    t = float(res.message.rsplit("t = ", 1)[1].split()[0])
    _has(f"e.g. {t:.1f} s into the paper's ΔPm step at P = 0, Pw = 0, Qw = −0.6 (issue 23)")
    vec = om.solve_operating_point(BASE, om.OperatingConditions(P=0.4, Pw=0.0, Qw=-0.6), VECTOR)
    _has(f"its rectifier needs {need:.3f} pu, so Vdc ≥ {2 * need / vec.u['M1']:.2f} pu with M1 held")


def test_with_the_papers_cdc_the_modulation_limit_can_cost_a_pole_slip() -> None:
    sc = S.fault("infinite_bus", 5.0, t=1.0, t_end=3.0)
    p = om.SystemParams()
    limited = om.simulate(om.solve_operating_point(p, om.LIGHT, VECTOR), sc)
    free = om.simulate(om.solve_operating_point(p, om.LIGHT, dataclasses.replace(
        VECTOR, vector=om.VectorControl(modulation_limit=False))), sc)
    assert limited.status == "pole_slip" and free.status == "ok"
    _has(f"rode through with M2 up to {np.max(free.y['M2']):.2f}, now slips a pole")


def test_the_current_limit_paragraph() -> None:
    damped = om.SystemParams(D=10.0)
    sc = om.Scenario(events=[om.Fault(t=1.0, location="pcc", cycles=5.0)], t_end=6.0)
    free = om.simulate(om.solve_operating_point(damped, om.LIGHT, VECTOR), sc)
    lim = om.simulate(om.solve_operating_point(damped, om.LIGHT, dataclasses.replace(VECTOR, I_max=1.5)),
                      sc)
    _has(f"drives |I2| to {free.y['I2'].max():.1f} pu without a limit; with I_max = 1.5 it stays "
         f"at 1.5 pu, at the limit for {lim.metrics['time_at_current_limit_s']:.2f} s")


def test_the_controllability_sentence() -> None:
    paper, base = _residues("paper"), _residues("base admittance")
    order = sorted((i for i in ("Vdc_sup", "Pw", "Upss", "iq_sup", "id_sup")),
                   key=lambda i: -paper[f"ctrl {i}"])
    assert order == ["Vdc_sup", "Pw", "Upss", "iq_sup", "id_sup"]
    _has(f"PBH controllability at light: Vdc_sup {paper['ctrl Vdc_sup']:.3f} "
         f"({base['ctrl Vdc_sup']:.4f} with the base-admittance Cdc), Pw {paper['ctrl Pw']:.3f}, "
         f"Upss {paper['ctrl Upss']:.3f}, iq_sup {paper['ctrl iq_sup']:.3f}, "
         f"id_sup {paper['ctrl id_sup']:.3f}.")


def test_control_md_names_the_vector_inputs_ranges() -> None:
    """docs/control.md's actuator table: the ranges :func:`owpp_model.actuator_range` gives."""
    text = (DOC.parent / "control.md").read_text(encoding="utf-8")
    op = om.solve_operating_point(om.SystemParams(), om.LIGHT, VECTOR)
    assert om.actuator_range(op, "id_sup") == om.actuator_range(op, "iq_sup") == (-0.3, 0.3)
    lo, hi = om.actuator_range(op, "Vdc_sup")
    assert "| id_sup, iq_sup | ± I_MARGIN = ± 0.3 pu |" in text
    assert f"| Vdc_sup | ± VDC_MARGIN·Vdc_ref = ± {hi:.1f} pu |" in text and lo == -hi
    assert f"threshold {om.VectorControl().chopper_on:g} Vdc_ref" in text
