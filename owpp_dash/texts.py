"""The teaching texts of the dashboard's views (markdown, no code)."""

from __future__ import annotations

__all__ = [
    "TEACH_SIM", "TEACH_NEURAL", "TEACH_SELECTION", "TEACH_MODES", "TEACH_RANKING",
    "TEACH_SWEEP", "TEACH_OP", "TEACH_BEST_PAIR", "MODES_WHY", "TEACH_DISTURBANCE_TAB",
]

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
conditions, computed in a few seconds for any other point) and keeps learning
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
