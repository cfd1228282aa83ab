"""The weights file: cache key, atomic write, verified read.

:func:`cache_key` hashes everything the weights depend on (plant parameters,
operating conditions, options, network sizes, seed, Ts, the pre-training
options); :func:`save_weights` stores the weights with that key and a SHA-256
digest of the content, :func:`load_weights` refuses a file whose key differs
(:class:`StaleWeightsError`) or whose content does not match its digest, is
truncated or is not a weights file (:class:`CorruptWeightsError`).

Writes are atomic: the file is written to a temporary file in the same
directory, flushed and fsync'ed, then renamed over the target with
:func:`os.replace`, so a reader (or a second writer of the same key) sees the
old file or the new one, never a mixture. Files are read with
``torch.load(weights_only=True)`` (no code is unpickled).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import os
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from owpp_model.controllers.neural import NeuralDampingController
from owpp_model.model.param_checks import KEY_OMIT_DEFAULT

__all__ = [
    "KEY_DIGITS",
    "TMP_SUFFIX",
    "WEIGHTS_FORMAT",
    "WEIGHTS_VERSION",
    "CorruptWeightsError",
    "StaleWeightsError",
    "cache_key",
    "canonical",
    "clean_stale_tmp",
    "controller_from_state",
    "load_controller",
    "load_weights",
    "save_weights",
]

WEIGHTS_FORMAT = "owpp-neural-weights"
#: Part of every cache key: bumping it retrains everything.
WEIGHTS_VERSION = 1
#: Suffix of the temporary files of an atomic write.
TMP_SUFFIX = ".tmp"
#: A temporary file older than this (s) belongs to a writer that died.
STALE_TMP_S = 600.0


class StaleWeightsError(ValueError):
    """Stored weights were trained for different parameters than expected."""


class CorruptWeightsError(ValueError):
    """A weights file is truncated, damaged or not a weights file at all."""


KEY_DIGITS = 12
"""Significant digits of a float in a cache key.

Derived numbers (the EM mode's frequency ``f_mode``, operating-point values)
differ in their last bits between CPUs, whose BLAS kernels round differently
(measured: AVX-512 vs Zen kernels of OpenBLAS); hashed exactly, the shipped
weights' keys would match on one kind of CPU only. 12 digits keep 1.2 and
1.20000000001 apart."""


def _omitted(f: dataclasses.Field, value: Any) -> bool:
    """True for a field marked ``KEY_OMIT_DEFAULT`` that holds its default value."""
    return bool(f.metadata.get(KEY_OMIT_DEFAULT)) and value == f.default


def canonical(obj: Any) -> Any:
    """JSON-able canonical form: floats to :data:`KEY_DIGITS` significant digits (repr),
    mappings sorted, arrays as lists.

    A dataclass field marked :data:`owpp_model.model.param_checks.KEY_OMIT_DEFAULT` (added after weights
    were shipped, changing nothing at its default, e.g. the exciter ceiling) is left out
    while it holds its default, so the keys of the shipped weights stay what they were.
    """
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__dataclass__": type(obj).__name__,
                **{f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                   if not _omitted(f, getattr(obj, f.name))}}
    if isinstance(obj, Mapping):
        return {str(k): canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, enum.Enum):
        return canonical(obj.value)
    if isinstance(obj, bool | None | str):
        return obj
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return {"__float__": repr(float(f"{float(obj):.{KEY_DIGITS}g}"))}
    if isinstance(obj, np.ndarray | torch.Tensor):
        arr = obj.detach().cpu().numpy() if isinstance(obj, torch.Tensor) else obj
        return {"__array__": list(arr.shape), "data": [canonical(v) for v in arr.ravel().tolist()]}
    if isinstance(obj, list | tuple):
        return [canonical(v) for v in obj]
    raise TypeError(f"cannot hash a {type(obj).__name__} into a cache key: {obj!r}")


def cache_key(params: Mapping[str, Any]) -> str:
    """Hash of everything trained weights depend on.

    Parameters
    ----------
    params : Mapping
        Nested mappings, dataclasses (e.g. ``SystemParams``), numbers, strings,
        sequences and arrays: plant parameters, operating conditions, model
        options, network sizes, seed, Ts, pre-training options. Floats are
        hashed to :data:`KEY_DIGITS` significant digits, so 1.2 and
        1.20000000001 differ but a last-bit difference between CPUs does not.

    Returns
    -------
    str
        64 hex digits (SHA-256 of the canonical JSON form).
    """
    text = json.dumps({"format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION,
                       "params": canonical(params)}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _digest(blob: Mapping[str, Any]) -> str:
    """SHA-256 of a weights blob's content (every field but ``digest``, tensors by bytes)."""
    h = hashlib.sha256()
    for name in sorted(k for k in blob if k != "digest"):
        value = blob[name]
        h.update(name.encode() + b"\0")
        if isinstance(value, Mapping):
            for k in sorted(value):
                t = value[k].detach().cpu().contiguous()
                h.update(f"{k}:{t.dtype}:{tuple(t.shape)}\0".encode())
                h.update(t.numpy().tobytes())
        else:
            h.update(json.dumps(value).encode() + b"\0")
    return h.hexdigest()


def clean_stale_tmp(directory: str | Path, *, older_than: float = STALE_TMP_S) -> list[Path]:
    """Remove temporary files of atomic writes that died (older than ``older_than`` s).

    A temporary file is removed only once it is old enough that no live
    writer can still be filling it. Returns the removed paths.
    """
    removed = []
    now = time.time()
    for p in Path(directory).glob(f".neural_*.pt.*{TMP_SUFFIX}"):
        with contextlib.suppress(OSError):
            if now - p.stat().st_mtime > older_than:
                p.unlink()
                removed.append(p)
    return removed


def _atomic_save(blob: Mapping[str, Any], path: Path) -> None:
    """``torch.save`` to a temporary file in ``path``'s directory, fsync, rename over ``path``."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(dict(blob), fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)  # atomic: readers see the old or the new file
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # persist the rename (POSIX; not possible everywhere)
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def save_weights(path: str | Path, controller: NeuralDampingController, *, key: str,
                 params: Mapping[str, Any] | None = None,
                 meta: Mapping[str, Any] | None = None) -> Path:
    """Store a controller's weights with the key they were trained for, atomically.

    Parameters
    ----------
    path : str or Path
        File to write (parent directories are created). Stale temporary
        files of dead writers in its directory are removed.
    controller : NeuralDampingController
        Its current weights and configuration are stored.
    key : str
        :func:`cache_key` of what the weights depend on.
    params : Mapping, optional
        What was hashed; stored as JSON so that a stale-key error can say
        which entries changed.
    meta : Mapping, optional
        Free JSON-able information (loss figures, date), stored as JSON.

    Returns
    -------
    Path
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_tmp(path.parent)
    state = controller.state_dict()
    blob: dict[str, Any] = {
        "format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION, "key": key,
        "config_json": json.dumps(state["config"], sort_keys=True),
        "options_json": json.dumps(state["options"], sort_keys=True),
        "params_json": json.dumps(canonical(params)) if params is not None else "",
        "meta_json": json.dumps(meta if meta is not None else {}, default=str),
        "identifier": state["identifier"], "controller": state["controller"],
    }
    blob["digest"] = _digest(blob)
    _atomic_save(blob, path)
    return path


def _flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(obj, dict) and "__float__" not in obj and "__array__" not in obj:
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else k))
        return out
    return {prefix: obj}


def _show(v: Any) -> str:
    if isinstance(v, dict) and "__float__" in v:
        return v["__float__"]
    return "absent" if v is None else json.dumps(v)


def _read_verified(path: Path) -> dict[str, Any]:
    """``torch.load(weights_only=True)`` and the digest check; raises CorruptWeightsError."""
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as exc:  # truncated zip, bad pickle, foreign file: all unreadable
        raise CorruptWeightsError(f"{path} cannot be read as a weights file ({exc}); "
                                  "delete it or rerun owpp-pretrain") from exc
    if not isinstance(blob, dict) or blob.get("format") != WEIGHTS_FORMAT:
        raise CorruptWeightsError(f"{path} is not an {WEIGHTS_FORMAT} file")
    if blob.get("version") != WEIGHTS_VERSION:
        raise StaleWeightsError(f"{path} has format version {blob.get('version')}, "
                                f"this code reads {WEIGHTS_VERSION}; retrain (owpp-pretrain)")
    try:
        ok = blob.get("digest") == _digest(blob)
    except (AttributeError, TypeError, KeyError) as exc:
        raise CorruptWeightsError(f"{path} has malformed fields ({exc})") from exc
    if not ok:
        raise CorruptWeightsError(f"{path}: content does not match its SHA-256 digest "
                                  "(damaged or written by an incompatible tool)")
    return blob


def _stale_detail(stored: Any, expected: Mapping[str, Any] | None) -> str:
    if stored is None or expected is None:
        return ""
    a, b = _flatten(stored), _flatten(canonical(expected))
    changed = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
    if not changed:
        return ""
    shown = "; ".join(f"{k}: stored {_show(a.get(k))}, now {_show(b.get(k))}" for k in changed[:8])
    more = f" (+{len(changed) - 8} more)" if len(changed) > 8 else ""
    return f"; changed: {shown}{more}"


def load_weights(path: str | Path, expected_key: str | None, *,
                 expected_params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read and verify weights stored by :func:`save_weights`, refusing stale ones.

    Parameters
    ----------
    path : str or Path
    expected_key : str or None
        The key the caller needs; ``None`` skips the check (inspection only).
    expected_params : Mapping, optional
        What ``expected_key`` was computed from; used only to name the entries
        that differ in the error message.

    Returns
    -------
    dict
        A state dict for :meth:`NeuralDampingController.load_state_dict`
        (``config``, ``identifier``, ``controller``) plus ``key``, ``params``
        (the stored JSON) and ``meta``.

    Raises
    ------
    FileNotFoundError
        No file at ``path``.
    CorruptWeightsError
        Truncated, damaged (digest mismatch) or not a weights file.
    StaleWeightsError
        The stored key differs from ``expected_key`` (or an old format version).
    """
    path = Path(path)
    blob = _read_verified(path)
    stored_params = json.loads(blob["params_json"]) if blob["params_json"] else None
    if expected_key is not None and blob["key"] != expected_key:
        raise StaleWeightsError(
            f"stale neural weights in {path}: trained for key {blob['key'][:16]}, "
            f"expected {expected_key[:16]}{_stale_detail(stored_params, expected_params)}. "
            "Retrain them (owpp-pretrain) rather than reuse weights for other parameters.")
    return {
        "config": json.loads(blob["config_json"]),
        "options": json.loads(blob["options_json"]),
        "identifier": blob["identifier"],
        "controller": blob["controller"],
        "key": blob["key"],
        "params": stored_params,
        "meta": json.loads(blob["meta_json"]),
    }


def load_controller(path: str | Path, expected_key: str | None, *,
                    expected_params: Mapping[str, Any] | None = None,
                    cls: type[NeuralDampingController] = NeuralDampingController,
                    **overrides: Any) -> NeuralDampingController:
    """Build a :class:`NeuralDampingController` from a weights file.

    Sizes, scales, pair, limits, Ts and Td come from the file, and so do the
    run-time options (``eta_id``, ``eta_co``, ``optimizer``, bounds) unless
    given in ``overrides`` (which may also set ``backend``, ``excitation``,
    ...). Raises as :func:`load_weights` does.
    """
    state = load_weights(path, expected_key, expected_params=expected_params)
    return controller_from_state(state, cls=cls, **overrides)


#: Configuration entries fixed by the weights (``u_min`` and ``Td`` only when stored).
WEIGHT_FIXED = ("input", "output", "Ts", "u_max", "u_min", "n", "m", "n_y", "n_u", "residual",
                "omega_scale", "y_scale", "features", "y_features", "f_mode", "seed", "Td")


class WeightsOverrideError(ValueError):
    """An override names a setting the stored weights fix."""


def controller_from_state(state: Mapping[str, Any], *,
                          cls: type[NeuralDampingController] = NeuralDampingController,
                          **overrides: Any) -> NeuralDampingController:
    """Build a controller from a state dict (:meth:`NeuralDampingController.state_dict`).

    The stored configuration fixes sizes, scales, pair, limits, Ts and Td; the
    stored options are defaults that ``overrides`` may change.
    """
    cfg = dict(state["config"])
    fixed = {k: cfg[k] for k in WEIGHT_FIXED if k in cfg}
    if cfg["id_hidden"] != cfg["co_hidden"]:
        raise WeightsOverrideError("differing hidden sizes are not supported by "
                                   "controller_from_state")
    clash = sorted(set(overrides) & (set(WEIGHT_FIXED) | {"hidden"}))
    if clash:
        raise WeightsOverrideError(f"{clash} are fixed by the weights and cannot be overridden")
    kwargs = {**state.get("options", {}), **overrides}
    return cls(**fixed, hidden=cfg["id_hidden"], weights=state, **kwargs)
