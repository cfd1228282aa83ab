"""The result file: one xarray Dataset, netCDF-4 (HDF5) through h5netcdf.

Why netCDF-4: one self-describing file (dimensions, coordinates, units and
long names per variable, the whole spec and the code version as attributes)
that xarray, netCDF4-python, h5py, MATLAB, Julia and ``ncdump`` all read, with
strings (the limit names, solver messages, run statuses) stored natively. A
map of a few thousand cells is a few hundred kB, so Zarr's strengths (a
directory of independently written chunks, cloud stores) buy nothing here;
the chunk-wise resumption lives in the parts directory instead
(:mod:`owpp_model.study.store`). Complex eigenvalues are stored as real and
imaginary parts (netCDF has no complex type).

Layout (``FORMAT_VERSION`` 2): dimensions ``controller`` and the two axes,
named after the conditions they step (e.g. ``Pw`` and ``P``), each with its
values as a coordinate; per-cell variables on ``(x, y)``, per-controller ones
on ``(controller, x, y)``; global attributes listed in ``docs/atlas.md``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..atlas.grid import AtlasGrid
from ..atlas.small_signal import AtlasDesign
from .chunk import CELL_VARIABLES, CONTROLLER_VARIABLES, TRANSIENT_VARIABLES
from .spec import FORMAT_VERSION, StudySpec

__all__ = ["ENGINE", "assemble", "load_study", "study_attrs", "write_dataset"]

ENGINE = "h5netcdf"
"""xarray's netCDF engine for the result file."""


def _attr(v: object) -> object:
    """A netCDF-safe attribute value (bool -> int, None -> 'none')."""
    if isinstance(v, bool):
        return int(v)
    if v is None:
        return "none"
    return v


def study_attrs(spec: StudySpec, grid: AtlasGrid, design: AtlasDesign, code_version: str) -> dict:
    """The global attributes: the spec (JSON and flattened), the design, the code version."""
    a: dict[str, object] = {
        "title": "owpp-dash robustness atlas", "format_version": FORMAT_VERSION,
        "code_version": code_version, "spec_digest": spec.digest(), "spec_json": spec.to_json(),
        "x_axis": grid.x_name, "y_axis": grid.y_name, "cell_order": "cell = ix * n_y + iy",
        "controllers": ",".join(spec.controllers), "transient": int(spec.transient),
        "zeta_target": spec.zeta, "lead_lag_pair": f"{spec.input}->{spec.output}",
        "pss_signal": spec.pss_signal, "chunk_cells": spec.chunk_cells,
        "cct_tol_s": spec.cct_tol, "cct_upper_s": spec.cct_upper,
        "zeta_min_definition": "min over all closed-loop eigenvalues of -Re(l)/|l|",
        "cct_definition": "longest fault duration whose run is transiently stable (passes the "
                          "first swing and the back swing after clearing without a pole slip), "
                          "bisection to cct_tol_s on [0, cct_upper_s]; the stable end of the final "
                          "bracket; independent of t_end",
        "post_fault_definition": "the post-fault network is the pre-fault one (no line tripped): "
                                 "post_fault_zeta_min is zeta_min of the cell's closed loop; < 0: "
                                 "every fault is followed by a growing oscillation",
    }
    for prefix, obj in (("base_", spec.base), ("design_", spec.design_point), ("fault_", spec.fault),
                        ("param_", spec.params), ("option_", spec.options)):
        for f in dataclasses.fields(obj):
            a[prefix + f.name] = _attr(getattr(obj, f.name))
    for prefix, c in (("pss_", design.pss), ("lead_lag_fixed_", design.lead_lag)):
        a.update({prefix + "K": c.K, prefix + "Tw": c.Tw, prefix + "stages": np.array(c.stage_list).ravel(),
                  prefix + "u_min": c.u_min, prefix + "u_max": c.u_max, prefix + "Ts": c.Ts})
    a["lead_lag_fixed_reached"] = int(bool(design.lead_lag.design.get("reached")))
    return a


def assemble(spec: StudySpec, grid: AtlasGrid, chunks: Iterable[tuple[np.ndarray, dict]],
             attrs: dict):
    """The Dataset from ``(cells, arrays)`` pairs covering every cell once.

    Returns
    -------
    xarray.Dataset
    """
    import xarray as xr

    n_x, n_y = grid.shape
    n_c = len(spec.controllers)
    names = [*CELL_VARIABLES, *(k for k in CONTROLLER_VARIABLES
                                if spec.transient or k not in TRANSIENT_VARIABLES)]
    full: dict[str, np.ndarray] = {}
    for cells, arrays in chunks:
        for name in names:
            a = arrays[name]
            if name not in full:
                lead = (n_c,) if name in CONTROLLER_VARIABLES else ()
                dtype = object if a.dtype.kind == "U" else a.dtype
                full[name] = np.empty(lead + (grid.size,), dtype=dtype)
            full[name][..., cells] = a
    dims2, dims3 = (grid.x_name, grid.y_name), ("controller", grid.x_name, grid.y_name)
    data = {}
    for name in names:
        a = full[name]
        if a.dtype == object:
            a = a.astype(str)
        if name in CONTROLLER_VARIABLES:
            units, long = CONTROLLER_VARIABLES[name]
            data[name] = (dims3, a.reshape(n_c, n_x, n_y), {"units": units, "long_name": long})
        else:
            units, long = CELL_VARIABLES[name]
            data[name] = (dims2, a.reshape(n_x, n_y), {"units": units, "long_name": long})
    coords = {"controller": list(spec.controllers),
              grid.x_name: (grid.x_name, grid.x, {"units": "pu"}),
              grid.y_name: (grid.y_name, grid.y, {"units": "pu"})}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def write_dataset(ds, path: Path) -> None:
    """Write ``ds`` to ``path`` as netCDF-4 through a temporary file and an atomic rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        ds.to_netcdf(tmp, engine=ENGINE)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def load_study(path: Path | str):
    """Read a result file fully into memory (an ``xarray.Dataset``, the file closed)."""
    import xarray as xr

    return xr.load_dataset(path, engine=ENGINE)
