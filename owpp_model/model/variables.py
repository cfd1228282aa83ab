"""The model's variable names and their positions (re-exported by :mod:`owpp_model.model.params`).

Named positions: ``I_DELTA, I_OMEGA, I_EQ, I_EFD, I_VDC`` index the state vector in
:data:`STATES` order, ``I_M1, ..., I_EFD_REF`` the input vector in :data:`INPUTS` order
(plain ints, so they cost nothing in the simulator's inner loop). The vector-controlled
inverter appends :data:`VECTOR_STATES`, :data:`VECTOR_INPUTS` and :data:`VECTOR_OUTPUTS`
after them, so these positions hold for every model.
"""

from __future__ import annotations

__all__ = [
    "CANDIDATE_INPUTS", "CONTROL_INPUTS", "HVDC_ONLY_INPUTS", "HVDC_ONLY_OUTPUTS",
    "HVDC_ONLY_STATES", "I_DELTA", "I_DELTA1", "I_DELTA2", "I_EFD", "I_EFD_REF", "I_EQ", "I_M1",
    "I_M2", "I_OMEGA", "I_PM", "I_PW", "I_QW", "I_UPSS", "I_VDC", "I_VREF", "INPUTS", "OUTPUTS",
    "STATES", "VECTOR_INPUTS", "VECTOR_OUTPUTS", "VECTOR_STATES",
]

STATES: tuple[str, ...] = ("delta", "omega", "Eq_prime", "Efd", "Vdc")
"""State names: rotor angle δ (rad, from the infinite bus), speed deviation Δω
(pu), q-axis transient EMF E'q (pu), field voltage Efd (pu), DC-link voltage
Vdc (pu)."""

INPUTS: tuple[str, ...] = ("M1", "delta1", "M2", "delta2", "Pw", "Qw", "Upss", "Pm", "Vref",
                           "Efd_ref")
"""Input names. ``M1, delta1`` rectifier modulation index and angle, ``M2,
delta2`` inverter modulation index and angle (rad), ``Pw, Qw`` wind-farm power,
``Upss`` the exciter's supplementary (PSS) input, ``Pm`` mechanical power,
``Vref`` the exciter's terminal-voltage setpoint and ``Efd_ref`` its
field-voltage setpoint (the field voltage at ``Vt = Vref``; the whole field
voltage with manual excitation, KA = 0), both pu."""

CONTROL_INPUTS: tuple[str, ...] = INPUTS[:7]
"""The paper's seven candidate control inputs (Pm, Vref and Efd_ref are setpoints, stepped
only as disturbances)."""

OUTPUTS: tuple[str, ...] = ("delta", "omega", "Pe", "Vt", "Vm", "V1", "Vdc", "Phvdc", "Qhvdc")
"""Output names: δ (rad), Δω (pu), SG electrical power Pe, SG terminal voltage
magnitude Vt, PCC voltage magnitude Vm, wind-farm terminal voltage magnitude
V1, DC voltage Vdc, and the active/reactive power Phvdc/Qhvdc the inverter
delivers to the PCC (all pu)."""

VECTOR_STATES: tuple[str, ...] = ("theta_pll", "x_pll", "i2d", "i2q", "x_dc", "x_ac")
"""States added after :data:`STATES` by the vector-controlled inverter
(``ModelOptions(converter_control="vector")``, docs/model.md section "Vector control"):
the PLL angle θ_pll (rad, from the infinite bus) and its integrator x_pll (pu
frequency deviation), the inverter current in the PLL frame i2d (active), i2q
(reactive, positive delivers Q) in pu, and the integrators of the DC-voltage
(x_dc) and AC-voltage / Q (x_ac) controllers, pu current."""

VECTOR_INPUTS: tuple[str, ...] = ("id_sup", "iq_sup", "Vdc_sup")
"""Inputs added after :data:`INPUTS` by vector control: the supplementary
active- and reactive-current references (pu) and the supplementary DC-voltage reference
``Vdc_sup`` (pu, added to ``Vdc_ref`` of the inverter, the station that controls Vdc), where
a damping controller acts."""

VECTOR_OUTPUTS: tuple[str, ...] = ("I2", "vq_pll")
"""Outputs added after :data:`OUTPUTS` by vector control: the inverter current
magnitude |I2| (pu) and the PCC voltage's quadrature component in the PLL frame
(pu; zero when the PLL is locked)."""

CANDIDATE_INPUTS: tuple[str, ...] = INPUTS[:7] + VECTOR_INPUTS
"""Every candidate damping input of any model: the paper's seven and the two
supplementary current references of vector control (a model ranks those it has)."""

I_DELTA, I_OMEGA, I_EQ, I_EFD, I_VDC = (
    STATES.index(s) for s in ("delta", "omega", "Eq_prime", "Efd", "Vdc"))
"""Positions of the states in :data:`STATES` (and in ``OperatingPoint.x0``, the
simulator's state vector, the rows of the full Jacobians). The 4-state model
without HVDC keeps the first four at the same positions."""

I_M1, I_DELTA1, I_M2, I_DELTA2, I_PW, I_QW, I_UPSS, I_PM, I_VREF, I_EFD_REF = (
    INPUTS.index(s) for s in ("M1", "delta1", "M2", "delta2", "Pw", "Qw", "Upss", "Pm", "Vref",
                              "Efd_ref"))
"""Positions of the inputs in :data:`INPUTS` (and in ``OperatingPoint.u0``). A
:class:`~owpp_model.LinearModel` without HVDC has fewer inputs: index its
columns by name (``lin.input_index``), not with these."""

HVDC_ONLY_STATES = frozenset({"Vdc"})
HVDC_ONLY_INPUTS = frozenset({"M1", "delta1", "M2", "delta2", "Pw", "Qw"})
HVDC_ONLY_OUTPUTS = frozenset({"V1", "Vdc", "Phvdc", "Qhvdc"})
