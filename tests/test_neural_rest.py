"""docs/control.md section 9, the neural controller at rest, recomputed (issue 21, item 7).

For every shipped pre-trained pair (δ → M2 and Vt → M2 at both Table 1 points):
the network's own offset ``u_scale g(0)``, what that offset would do if it were
not subtracted (the same weights, frozen, run through :class:`Uncorrected`, the
controller as it was before the fix), what the controller does at rest now
(20 s with no disturbance, learning online and frozen), and the frozen
small-signal loop's rightmost eigenvalue. Also the sentences of the section:
the light Vt → M2 run leaves rest at the growth rate of that eigenvalue (the
loop's instability, not an offset), and the heavy frozen Vt → M2 paper run.
``python tests/test_neural_rest.py`` prints the table as the doc shows it.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from doc_tables import marked_table

import owpp_model as om
from owpp_model.atlas.neural_frozen import discrete_loop, frozen_neural
from owpp_model.controllers.neural.features import difference_basis
from owpp_model.controllers.sampled_loop import s_plane, zoh
from owpp_model.model.actuators import headroom
from owpp_model.paper.claim3 import Point, design, run_one

DOC = Path(__file__).resolve().parents[1] / "docs" / "control.md"
REST = 20.0
"""Length of the runs at rest, s."""
POINTS = {"light": 0.0, "heavy": 1.0}
PAIRS = {"delta": "δ→M2", "Vt": "Vt→M2"}


class Uncorrected:
    """The frozen controller as it was before the fix: the network's raw output ``g(x)``
    fed back and commanded, no subtraction of ``g(0)``, the histories started at zero.

    Protocol v2 (``reset``, ``step``, ``applied``); learning off, so the identifier
    plays no part. Built from a :class:`NeuralDampingController`'s present weights.
    """

    def __init__(self, c) -> None:
        net = c.controller
        self.input, self.output, self.Ts, self.Td = c.input, c.output, c.Ts, c.Td   # same delay
        self.u_min, self.u_max, self.u_scale, self.y_scale = c.u_min, c.u_max, c.u_scale, c.y_scale
        self.W1 = net.W1.detach().numpy().copy()
        self.b1 = net.b1.detach().numpy().copy()
        self.w2 = net.W2.detach().numpy()[0].copy()
        self.b2 = float(net.b2.detach().numpy()[0])
        self.n_y, self.n_u = net.n_y, net.n_u
        self.T = difference_basis(self.n_y, c.Ts, c.f_mode, c.y_features)
        self.reset()

    def reset(self) -> None:
        self.yh: np.ndarray | None = None
        self.vh = np.zeros(self.n_u)

    def step(self, y: float, omega: float) -> float:
        yn = y / self.y_scale
        self.yh = np.full(self.n_y, yn) if self.yh is None else np.concatenate([[yn], self.yh[:-1]])
        x = np.concatenate([self.T @ self.yh, self.vh])
        v = math.tanh(float(self.w2 @ np.tanh(self.W1 @ x + self.b1)) + self.b2)
        self.vh = np.concatenate([[v], self.vh[:-1]])
        return min(max(self.u_scale * v, self.u_min), self.u_max)

    def applied(self, u: float) -> None:
        pass


def _rest(point: str, ctrl) -> dict[str, float]:
    """max |u_cmd| / u_scale and max |δ - δ0| (degrees) over REST s with no disturbance."""
    pt = _point(point)
    ctrl.reset()
    res = om.simulate(pt.op, om.Scenario((), t_end=REST), ctrl)
    assert res.status == "ok"
    u = np.asarray(res.y["u_cmd"])
    return {"u": float(np.abs(u).max() / ctrl.u_scale),
            "ddelta": float(np.degrees(np.abs(res.y["delta"] - res.y["delta"][0]).max())),
            "t": np.asarray(res.t), "u_t": u}


@cache
def _point(point: str) -> Point:
    return Point.at(POINTS[point])


def _rightmost(point: str, output: str) -> complex:
    """The rightmost eigenvalue (1/s, upper half plane) of the frozen controller's sampled loop."""
    pt = _point(point)
    fz = frozen_neural(design("neural frozen", output, pt))
    lin = pt.lin
    b = lin.B[:, [lin.input_index("M2")]]
    c = lin.C[[lin.output_index(output)], :]
    d = np.array([lin.D[lin.output_index(output), lin.input_index("M2")]])
    Phi, Gamma = zoh(lin.A[None], b[None], fz.Ts)
    s = s_plane(np.linalg.eigvals(discrete_loop(Phi, Gamma, c[None], d, fz)[0]), fz.Ts)
    s = s[s.imag >= 0]
    return complex(s[np.argmax(s.real)])


def _g(x: float) -> str:
    return f"{x:.2g}" if abs(x) < 1e-3 else f"{x:.3f}"


@cache
def rows() -> list[list[str]]:
    out = []
    for point in POINTS:
        for output, pair in PAIRS.items():
            frozen = design("neural frozen", output, _point(point))
            online = design("neural online", output, _point(point))
            fz = frozen_neural(frozen)
            before = _rest(point, Uncorrected(frozen))
            now_on, now_fr = _rest(point, online), _rest(point, frozen)
            s = _rightmost(point, output)
            out.append([point, pair, f"{fz.u_scale * fz.g_rest:+.4f}",
                        _g(before["u"]), f"{before['ddelta']:.1f}",
                        _g(now_on["u"]), _g(now_fr["u"]), f"{max(now_on['ddelta'], now_fr['ddelta']):.2g}",
                        f"{s.real:+.2f} ± {s.imag:.2f}j"])
    return out


def _text() -> str:
    return " ".join(DOC.read_text(encoding="utf-8").split()).replace("−", "-")


def _num(cell: str) -> str:
    return cell.replace("−", "-")


def test_the_rest_table_is_the_model_s() -> None:
    cols, drows = marked_table(DOC.read_text(encoding="utf-8"), "<!-- control:neural_rest -->")
    assert len(cols) == 9
    assert [[_num(c) for c in r] for r in drows] == rows()


def test_the_controller_is_zero_at_rest_wherever_its_loop_is_stable_at_rest() -> None:
    """The issue's criterion: max |u| at rest below 1e-3 of the range, for every shipped pair
    except the one whose loop is unstable at rest (light Vt → M2, next test)."""
    for r in rows():
        point, pair = r[0], r[1]
        if (point, pair) == ("light", "Vt→M2"):
            continue
        assert float(r[5]) < 1e-12 and float(r[6]) < 1e-12, r
    offsets = [abs(float(r[2])) for r in rows()]
    assert min(offsets) > 5e-3          # each network alone would command a step
    assert max(float(r[3]) for r in rows()) > 0.1   # and the uncorrected controller leaves rest


def test_light_vt_m2_leaves_rest_at_its_loop_s_growth_rate() -> None:
    """The light Vt → M2 controller commands 0 at rest, but its loop is unstable there: the
    round-off of the steady state grows at the rate of the rightmost eigenvalue."""
    frozen = design("neural frozen", "Vt", _point("light"))
    r = _rest("light", frozen)
    s = _rightmost("light", "Vt")
    t, u = r["t"], np.abs(r["u_t"])
    grow = (t > 1.0) & (u > 1e-12) & (u < 1e-5)          # linear growth, far from the limits
    assert grow.sum() > 50
    pk = grow & (u >= np.maximum(np.roll(u, 1), np.roll(u, -1)))
    rate = float(np.polyfit(t[pk], np.log(u[pk]), 1)[0])
    print(f"growth {rate:.2f} 1/s, rightmost eigenvalue {s:.3f}")
    assert s.real > 1.0 and rate == pytest.approx(s.real, rel=0.1)
    text = _text()
    assert f"{s.real:+.2f} ± {s.imag:.2f}j 1/s" in text
    assert f"a {s.imag / (2 * math.pi):.1f} Hz mode" in text
    first = np.flatnonzero(r["u_t"])[0]
    up = headroom(_point("light").op, "M2")[1]
    at_up = np.flatnonzero(r["u_t"] >= up)[0]
    assert f"a first non-zero command of {abs(r['u_t'][first]):.0e} at {t[first]:.2f} s" in text
    assert f"reaches M2's upward headroom at {t[at_up]:.2f} s" in text
    lin = _point("light").lin
    d = lin.D[lin.output_index("Vt"), lin.input_index("M2")]
    assert f"∂Vt/∂M2 = {d:.3f}" in text


def test_the_heavy_frozen_vt_m2_paper_run() -> None:
    pt = _point("heavy")
    r = run_one(design("neural frozen", "Vt", pt), "neural frozen", "Vt", pt, "heavy")
    s = _rightmost("heavy", "Vt")
    none = run_one(None, "none", "Vt", pt, "heavy")
    assert r.status == "pole_slip" and r.t_end < 10.0       # before the fault at 10 s
    text = _text()
    assert f"slips a pole at {r.t_end:.2f} s" in text
    assert f"none: {none.t_end:.2f} s" in text
    assert abs(s.imag) < 5                                   # the EM mode is the rightmost
    assert f"at heavy the EM mode at {s.real:+.3f} ± {s.imag:.3f}j against the open loop's " \
        f"{_open_em(pt).real:+.3f}" in text
    assert s.real > 0 and _open_em(pt).real > s.real


def _open_em(pt: Point) -> complex:
    """The open loop's EM eigenvalue (upper half plane)."""
    from owpp_model.atlas.loop import loop_modes

    return complex(loop_modes(pt.lin.A[None]).em[0])


def test_the_washout_numbers() -> None:
    """13.5 % of the offset after 20 s (Tw = 10 s) and the lead at the EM frequency."""
    text = _text()
    assert f"{100 * math.exp(-20.0 / 10.0):.1f} % of the offset is still commanded after 20 s" in text
    lead = [math.degrees(math.atan(1.0 / (abs(_open_em(_point(p)).imag) * 10.0))) for p in POINTS]
    assert f"({lead[0]:.1f}° at light, {lead[1]:.1f}° at heavy)" in text


def test_the_delay_sentences() -> None:
    """"20 ms for δ → M2 and Vt → M2 ..., 0 for a signal measured where its actuator is", and
    the shipped controllers of the table run with it."""
    from owpp_model.controllers.sampled_loop import default_delay

    text = _text()
    ms = {1e3 * default_delay("M2", y) for y in PAIRS}
    assert ms == {20.0} and "20 ms for δ → M2 and Vt → M2" in text
    assert default_delay("M2", "Vm") == 0.0 and default_delay("Upss", "omega") == 0.0
    assert "0 for a signal measured where its actuator is" in text
    for point in POINTS:
        for output in PAIRS:
            assert design("neural frozen", output, _point(point)).Td == 0.02


if __name__ == "__main__":
    print("| " + " | ".join(["point", "pair", "u_scale g(0)", "uncorrected: max |u|/range",
                             "uncorrected: max |Δδ| °", "now online: max |u|/range",
                             "now frozen: max |u|/range", "now: max |Δδ| °",
                             "frozen loop, rightmost eigenvalue 1/s"]) + " |")
    print("|" + "---|" * 9)
    for r in rows():
        print("| " + " | ".join(c.replace("-", "−") for c in r) + " |")
    print("light Vt rightmost", _rightmost("light", "Vt"), "heavy Vt", _rightmost("heavy", "Vt"))
