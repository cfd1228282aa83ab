"""The teaching texts of the dashboard's views (markdown, no code)."""

from __future__ import annotations

__all__ = [
    "TEACH_SIM", "TEACH_NEURAL", "TEACH_SELECTION", "TEACH_MODES", "TEACH_RANKING",
    "TEACH_SWEEP", "TEACH_OP", "TEACH_BEST_PAIR", "MODES_WHY", "TEACH_DISTURBANCE_TAB",
    "TEACH_MODE_SHAPE", "TEACH_LOCUS", "TEACH_PARAMS", "TEACH_SIM_MODEL", "RESOURCE_LIMITS",
    "EXCITER_CEILING_HINT",
    "CURRENT_LIMIT_HINT",
    "TEACH_CONVERTER_MODEL",
]

EXCITER_CEILING_HINT = ("Limit the field voltage Efd to −6.4 … 7.0 pu (a thyristor exciter's "
                        "ceiling, Kundur Example 13.2) in nonlinear runs, without wind-up; the "
                        "Efd chart draws the limits. Small-signal results are the unlimited "
                        "model's.")
"""Hint of the exciter-ceiling checkbox (Model tab)."""

CURRENT_LIMIT_HINT = ("Vector control only: limit the inverter current |I2| to 1.5 pu in "
                      "nonlinear runs, reactive current first (its share goes to the PCC "
                      "voltage); the inverter glows in the 3D diagram while the limit acts.")
"""Hint of the converter-current-limit checkbox (Model tab)."""

TEACH_CONVERTER_MODEL = """\
**Converter model.** The paper's inverter is an open-loop voltage source: its
index M2 and angle δ2 are held, δ2 in the rotor's d-q frame (the paper) or
from the infinite bus. A real inverter is vector-controlled: a PLL locks to
the PCC voltage and a current loop follows references from a DC-voltage PI
(Vdc held) and an AC-voltage PI (|Vm| held); a damping controller then acts
through a supplementary current reference (id sup, iq sup), and M2, δ2 are no
longer inputs. The choice moves the EM mode: at the light point it swings at
0.39 Hz in the rotor frame, 0.88 Hz from the infinite bus and 0.62 Hz under
vector control.
"""

TEACH_SIM = """\
**Time responses of the full nonlinear model** (or its linearisation), computed
in a worker thread and streamed here while they run. Run uses the chosen
controller; *Compare all* overlays none, PSS, lead-lag and neural on the same
disturbance. Without a controller the EM mode grows when its damping is
negative — the rotor swings wider until it slips a pole (the run stops and says
so). The PSS acts on the exciter (Upss) from speed or power; the lead-lag acts on
the chosen pair. Both are designed on the linear model for the target ζ: by
residue phase compensation, handed over to an optimiser when that misses, or
optimised outright. The neural controller starts from weights pre-trained for
this operating point (the paper's pre-control phase: shipped for Table 1's
conditions, computed for any other point while the status line shows its progress
and the time left) and keeps learning
online while it acts. What reaches the plant is clipped to the controller's
limits and the actuator's headroom: the u chart shows the applied signal solid
and the commanded one dashed.
"""

TEACH_NEURAL = """\
**What the neural controller is doing.** Two tiny networks keep learning while
the system runs. The *identifier* predicts the next speed deviation Δω from
past Δω and past control outputs (top: plant and prediction on top of each
other once it has learnt). Its error (second plot) is small after the
pre-control phase, jumps when a fault suddenly changes the plant, and falls
again as it re-learns. The *controller* is trained through the identifier: each
sample its output is nudged so that the identifier's predicted Δω moves
towards zero. The weights plot shows both output layers adapting; the last plot
is the damping signal it adds to the chosen input.
"""

TEACH_SELECTION = """\
**What the bars mean.** For the electromechanical (EM) mode λ — the rotor
swinging against the grid — each bar on the left says how strongly an input can
*move* the mode (controllability), each bar on the right how strongly the mode
*shows* in a measured signal (observability). The paper's measure is the
smallest singular value of the PBH matrix `[λI − A, b_i]` (`[λI − A; c_j]`):
**zero means the input cannot touch the mode at all.**

**Why some inputs show 0.** With lossless converters and a constant-power wind
farm, the power entering the DC link is exactly Pw whatever M1, δ1 or Qw do: the
rectifier side cannot reach the generator. Choose the voltage-dependent wind
model in the *Model* tab and M1 and Qw come alive; δ1 stays at zero, since it
only turns the whole island's angle and the farm's power depends on |V1| alone.

**Units matter.** σ_min carries the units of `b_i` and `c_j` (radians vs per
unit), so compare inputs with the scale-aware measure (*Bar measure* in the *Model* tab)
before concluding which is "best".
"""

MODES_WHY = """\
**Why the mode grows without a controller.** With D = 0 nothing damps the rotor
mechanically, and in the paper's model the inverter's angle is locked to the
rotor: at the Table 1 points the EM mode has ζ = −0.113 (light) and −0.082
(heavy). Raise D in the *Model* tab and the circle moves left (ζ = 0 at
D ≈ 7.2 light, 4.5 heavy). Lowering KA does *not* help here: at the light point
KA = 20 gives ζ = −0.161 (worse); only a very low gain (KA ≈ 2) is positively
damped, and raising KA to 400 helps a little (ζ = −0.091). Switch the converter
angle frame to *network* and the EM mode is lightly but positively damped
whatever KA. A damping controller exists to add damping without giving up
voltage control.
"""
"""The Modes tab's paragraph of facts about the model (checked by tests/test_teaching_texts.py)."""

TEACH_MODES = """\
**The eigenvalue map.** Each cross is an eigenvalue of `A`; left of the axis
decays, right of it grows. Dotted rays are constant damping ratio ζ. The circled
pair is the EM mode (largest participation of δ and Δω).

""" + MODES_WHY

TEACH_RANKING = """\
**Ranking the pairs.** The joint measure is
`|w b_i| |c_j v| / (‖w‖‖b_i‖‖c_j‖‖v‖)`: the product of the scale-aware
controllability and observability, unchanged if a signal is rescaled. The
residue `R_ij = (c_j v)(w b_i)` is the gain from input *i* to output *j* through
the mode; its angle is what a lead-lag controller must compensate. These measures are
*screening*: they say which pairs can act, not which one damps best.
"""

TEACH_BEST_PAIR = """\
**Best pair by what a controller achieves** (the *Best pair* button). Every
pair that can act gets a controller (a PSS on Upss from Δω or Pe, else a
lead-lag), designed for the target ζ and checked at neighbouring operating
points; the best candidates are run on the chosen disturbance with the
nonlinear model and the real actuator limits. Pairs that keep synchronism come
first, ranked by ITAE of Δω × (1 + time at the limit) × (1 + shortfall of the
worst-case ζ below the target).
"""

TEACH_SWEEP = """\
**The paper's Fig. 3 algorithm.** Step the wind farm's P (or Q, or the SG
loading) around the current point; at each step solve the load flow, linearise,
find the EM mode and compute every measure. The dashed line is where you are.
Red shading: no operating point exists there (a line, transformer or converter
limit) — those points are not dropped silently.
"""

TEACH_OP = """\
**The operating point** solved from your sliders: the generator's load angle,
its internal voltages, the converters' modulation indices and the voltages at
each bus. Everything else on this page is linearised around it.
"""

TEACH_DISTURBANCE_TAB = """\
The disturbance itself is chosen above, beside Run. Choose **Custom** there to
set the step in mechanical power, the fault and the simulated time here.
"""

# The per-browser caps (docs/architecture.md "Resource bounds"); tests/test_resource_bounds.py
# checks each number against the code's constant.
RESOURCE_LIMITS = """\
_Limits per browser: simulated time ≤ 300 s (at most 30001 samples per run);
one job of each kind at a time (a new Run, Best pair or Export replaces the
running one, Stop ends it); closing the page stops its work; an export is at
most 4 MB; a pre-training asked for by several browsers runs once._
"""

# ---- the "Mode & controller" tab and the simulation model (checked by tests/test_teaching_views.py)
TEACH_MODE_SHAPE = """\
**The EM mode's shape.** Each arrow is one state's component vₖ of the right
eigenvector v of the EM mode: in the mode, state k swings as Re(vₖ e^(λt)), so
the arrow's length is its relative amplitude and its angle its phase.
**Normalisation:** v is divided by its largest component's magnitude and turned
so that δ points at 0°: the longest arrow has length 1 and every angle is a
phase relative to δ (counter-clockwise leads).

**Units.** The states carry different units (δ in rad; Δω, E'q, Efd and Vdc in
pu), so lengths compare only within this unit convention. Since δ' = ω0 Δω,
Δω = λ δ / ω0: its arrow is |λ| / ω0 times δ's (under 1 % at 50 Hz) and turned
by the angle of λ itself, a little under 90° while the mode grows and over 90°
once it is damped. At the Table 1 points Δω has the shortest arrow and Efd the
longest.

**Participation** pₖ = |vₖ wₖ| (w the left eigenvector; they sum to 1) does not
depend on units: rescaling a state leaves it unchanged. It says which states
the mode lives in: at the Table 1 points δ and Δω carry over 0.4 each, and
that is how the EM mode is recognised.
"""

TEACH_LOCUS = """\
**The controller in the loop.** The table lists the chosen controller as
designed at this operating point, H(s) = K · sTw/(1+sTw) · Π (1+sT1)/(1+sT2)
from the measured output to the actuator, as it runs: sampled every Ts in its
Tustin form, its command held until the next sample, and the measurement
delivered Td late (20 ms for a signal measured away from its actuator); the
simulations also clip its output to the limits. The closed-loop eigenvalues
are those of that sampled loop: the plant's states, plus one for the washout
and one per stage, one for the held command and one per sample of delay.

**Root locus in the gain.** Keep the time constants and scale K from 0 to twice
its design value: at 0× the loop is open and the EM mode is the open loop's; at
1× it is the design's closed-loop EM mode. Marker colour is the gain, faint
dots are the other closed-loop modes at every gain, dotted rays are constant ζ.
The EM mode is followed from the open loop gain by gain, so its path never
jumps; where another mode takes over most of the δ + Δω participation, the
figure marks it. At the light point that happens for the lead-lag M2 → δ from
about 1.6×; for the PSS on Δω it does not happen.
"""

TEACH_PARAMS = """\
**Every parameter of the model** at this setting, per unit on the system base
with time in s. The defaults are the paper's Appendix B, except f0 = 50 Hz,
which the paper does not state. KA, D, X3 and Cdc follow *Advanced parameters*
and are marked ✎ when they differ from the default.
"""

TEACH_SIM_MODEL = """\
**Nonlinear or linear?** *Nonlinear* integrates the full model: the network
solved at every step, the sines and products of the states as they are, faults
included. *Linear* steps ẋ = A x + B u at this operating point (exactly, by a
zero-order hold): the same A whose eigenvalues the Modes tab shows, so without
a controller a linear run grows at the EM mode's rate and frequency. With a
controller damping the mode, the paper's small steps (ΔM2 = 0.01, ΔPw = 0.1)
give δ traces within a tenth of the swing of each other; without one the swing
grows until it is no longer small and the two part. The linear model cannot
slip a pole: after ΔPm = 0.05 pu without a controller the nonlinear rotor
slips within 10 s, the linear one only grows (the run says *unstable*). A
fault is not a small disturbance: only the nonlinear model takes one. Both
clip the controller's output to its limits and to the actuator's headroom.
"""

TEACH_ATLAS = """\
**A controller away from its design point.** Each square is an operating
point of the grid around this one; its colour is ζ_min, the smallest damping
ratio of the closed loop there (blue: damped; red: some mode grows). The PSS
and the *fixed* lead-lag are designed once, at the ◆ (the point the map was
computed for) and kept everywhere; the *re-designed* lead-lag is designed
again in every square, the best this structure can do there. At the ◆ the two
lead-lags are the same controller. **Re-designed minus fixed** is what
adapting the design could gain at best: on the default map (Pw × P around the
light point) the re-designed one reaches ζ_min ≥ 0.1 in more squares than the
fixed one, and without a damping controller ζ_min is nowhere above 0.
Click a square to move the operating point there (✕: no operating point, the
hover names the limit). These are small-signal maps; the CCT maps (in *Map*,
computed on request) are the transient side, explained below the map, and `owpp-study
--transient` computes both on a finer grid (docs/atlas.md).
"""

TEACH_CCT = """\
**Transient: the critical clearing time (CCT).** The longest three-phase fault
at the infinite bus (at 1 s, then cleared) after which the rotor swings back:
it passes its first swing and its back swing without slipping a pole. Found
by bisection to 5 ms and searched up to 2 s (a square that survives 2 s is at
least that); it does not depend on how long the run is. Whether the
oscillation then dies out is another question, the damping of the point the
system returns to (the same point: the fault is cleared, no line is lost).
Without a controller it grows in almost every square (the hover says
"post-fault ζ_min < 0"), so any fault ends in a pole slip if one waits long
enough. On the default map (Pw × P around the light point) the fixed
lead-lag lengthens the CCT over no controller in most squares and shortens it
in none; the PSS allows a longer fault than the fixed lead-lag in most
squares; and re-designing the lead-lag in every square leaves its CCT
unchanged in most squares. The CCT is decided in a swing and a half, a
damping loop acts over many: damping buys a stable point after the fault
(ζ_min), hardly a longer CCT.
"""
