"""The optimiser's result on each OpenBLAS kernel: the spread docs/control.md states (section 3).

OpenBLAS picks its kernels when numpy loads, so each core type needs its own
process: this script runs :func:`designs` in a fresh interpreter per
``OPENBLAS_CORETYPE`` and prints, for every optimised design of the pairs table
whose smallest damping ratio differs by 0.01 or more between the kernels, the
values and their spread, then how many designs differ by how much.

Run from the repository root (about half a minute to a minute and a half per kernel on a
loaded 2-core machine)::

    PYTHONPATH=$PWD python benchmarks/blas_spread.py

``tests/test_control_doc.py::test_blas_spread_across_kernels`` runs it when
``OWPP_BLAS_SPREAD=1`` (it takes minutes, so not by default).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

CORES = ("SkylakeX", "Haswell", "Sandybridge", "Nehalem", "Prescott")
"""Core types asked for; OpenBLAS runs Prescott's request with its Katmai kernels (reported)."""
PAIR_INPUTS = ("M2", "delta2", "Pw", "Upss")
SPREAD_SHOWN = 0.01
"""Designs whose ζ_min differs by at least this much between kernels are listed."""


def designs() -> dict:
    """{"core": kernels in use, "z": {"point output->input": ζ_min}} of ``tune_lead_lag`` for every
    acting pair of the pairs table, under the kernels of this process."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    import blas_kernels

    import owpp_model as om
    from owpp_model.controllers.lead_lag.controller import em_residue
    from owpp_model.controllers.lead_lag.tuning import tune_lead_lag
    from owpp_model.model import actuators as act

    out: dict = {"core": blas_kernels.numpy_core(), "z": {}}
    for point, cond in (("light", om.LIGHT), ("heavy", om.HEAVY)):
        lin = om.linearize(om.solve_operating_point(om.SystemParams(), cond))
        for o in lin.outputs:
            for inp in PAIR_INPUTS:
                try:
                    em_residue(lin, inp, o)
                except ValueError:
                    continue
                lo, hi = (act.UPSS_MIN, act.UPSS_MAX) if inp == "Upss" else (-0.1, 0.1)
                c = tune_lead_lag(lin, inp, o, u_min=lo, u_max=hi)
                out["z"][f"{point} {o}->{inp}"] = c.design["zeta_min"]
    return out


def measure(cores: tuple[str, ...] = CORES) -> dict[str, dict]:
    """:func:`designs` in a fresh process per core type: {core asked for: its result}."""
    res = {}
    for core in cores:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # this checkout's owpp_model
        path = os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH", "")) if p)
        env = {**os.environ, "OPENBLAS_CORETYPE": core, "PYTHONPATH": path}
        code = "import json, blas_spread; print(json.dumps(blas_spread.designs()))"
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                           check=True, timeout=1800, cwd=os.path.dirname(os.path.abspath(__file__)))
        res[core] = json.loads(p.stdout.strip().splitlines()[-1])
    return res


def spread_rows(res: dict[str, dict]) -> list[tuple[str, str, list[float], float]]:
    """(point, pair, ζ_min per core, spread) of the designs spread by SPREAD_SHOWN or more,
    largest spread first."""
    cores = list(res)
    rows = []
    for key in res[cores[0]]["z"]:
        z = [res[c]["z"][key] for c in cores]
        point, pair = key.split(" ", 1)
        rows.append((point, pair.replace("->", " → "), z, max(z) - min(z)))
    return sorted(rows, key=lambda r: -r[3])


def main() -> None:
    res = measure()
    cores = list(res)
    names = [res[c]["core"] if res[c]["core"] == c else f"{res[c]['core']} ({c})" for c in cores]
    rows = spread_rows(res)
    print("| point | output → input | " + " | ".join(names) + " | spread |")
    print("|" + "---|" * (len(cores) + 3))
    for point, pair, z, s in rows:
        if s >= SPREAD_SHOWN:
            print(f"| {point} | {pair} | " + " | ".join(f"{v:.3f}" for v in z) + f" | {s:.3f} |")
    sp = [r[3] for r in rows]
    print(f"\n{len(sp)} designs: {sum(s <= 1e-3 for s in sp)} agree to 0.001, "
          f"{sum(s >= SPREAD_SHOWN for s in sp)} differ by {SPREAD_SHOWN} or more, largest {max(sp):.3f}")


if __name__ == "__main__":
    main()
