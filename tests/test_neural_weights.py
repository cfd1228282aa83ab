"""The weight cache: shipped weights read-only, a per-user cache, atomic and verified files.

Every test runs with ``OWPP_CACHE_DIR`` pointing into its own ``tmp_path``
(never the user's home).
"""

from __future__ import annotations

import hashlib
import os
import threading
import time

import numpy as np
import pytest
import torch

import owpp_model as om
from owpp_model.controllers import NeuralDampingController
from owpp_model.controllers.pretrain import (
    CACHE_ENV,
    SHIPPED_DIR,
    CorruptWeightsError,
    StaleWeightsError,
    cache_key,
    clean_stale_tmp,
    default_weights_path,
    load_controller,
    load_weights,
    plant_problem,
    pretrain_key,
    pretrained_controller,
    save_weights,
    user_cache_dir,
)
from owpp_model.controllers.pretrain import weights as W
from owpp_model.testing.toy_plant import ToyOscillator


@pytest.fixture(autouse=True)
def _cache_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)


def _package_data_digest() -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in SHIPPED_DIR.iterdir()}


def _trained(seed: int, steps: int = 200) -> NeuralDampingController:
    c = NeuralDampingController(seed=seed, eta_id=0.05)
    ToyOscillator().run(c, t_end=steps * 0.01, pulse=0.3, reset=True)
    return c


def test_user_cache_dir_follows_env_then_xdg_then_home(tmp_path, monkeypatch):
    assert user_cache_dir() == tmp_path / "cache"
    assert default_weights_path("ab" * 32) == tmp_path / "cache" / "weights" / f"neural_{'ab' * 8}.pt"
    monkeypatch.delenv(CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert user_cache_dir() == tmp_path / "xdg" / "owpp-dash"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")  # not absolute: ignored (XDG spec)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert user_cache_dir() == tmp_path / "home" / ".cache" / "owpp-dash"
    monkeypatch.setenv(CACHE_ENV, "")  # empty counts as unset
    assert user_cache_dir() == tmp_path / "home" / ".cache" / "owpp-dash"


@pytest.fixture(scope="module")
def heavy():
    import owpp_model as om

    params = om.SystemParams()
    return params, om.solve_operating_point(params, om.HEAVY)


def test_shipped_weights_are_read_and_nothing_is_written(heavy, tmp_path):
    params, op = heavy
    before = _package_data_digest()
    c = pretrained_controller(params, op, output="delta", input="M2", save=True)
    key, _ = pretrain_key(plant_problem(params, op, output="delta"))
    shipped = load_weights(SHIPPED_DIR / f"neural_{key[:16]}.pt", key)
    np.testing.assert_array_equal(c.identifier.W1.detach().numpy(),
                                  shipped["identifier"]["W1"].numpy())
    assert not (tmp_path / "cache").exists()  # a hit writes nothing, anywhere
    assert _package_data_digest() == before
    # every shipped file verifies (digest, format, key in its name)
    for p in SHIPPED_DIR.glob("neural_*.pt"):
        s = load_weights(p, None)
        assert p.name == f"neural_{s['key'][:16]}.pt"


def test_concurrent_writers_of_one_key_never_leave_a_corrupt_file(tmp_path):
    path = tmp_path / "w" / "neural_0123456789abcdef.pt"
    ctrls = [_trained(1), _trained(2)]
    expected = [c.identifier.flat_numpy().copy() for c in ctrls]
    key = "0123456789abcdef" * 4
    save_weights(path, ctrls[0], key=key)
    errors: list[BaseException] = []
    stop = threading.Event()

    def write(c):
        try:
            for _ in range(25):
                save_weights(path, c, key=key)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    def read():
        while not stop.is_set():
            try:
                got = load_controller(path, key).identifier.flat_numpy()
                assert any(np.array_equal(got, e) for e in expected)
            except BaseException as exc:  # noqa: BLE001
                errors.append(exc)
                return

    threads = [threading.Thread(target=write, args=(c,)) for c in ctrls]
    reader = threading.Thread(target=read)
    reader.start()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    stop.set()
    reader.join()
    assert not errors, errors[:3]
    assert list(path.parent.iterdir()) == [path]  # no temporary file left behind
    load_weights(path, key)


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "neural_x.pt"
    c = _trained(3)
    save_weights(path, c, key="k" * 64)
    old = path.read_bytes()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(W.torch, "save", boom)
    with pytest.raises(OSError, match="disk full"):
        save_weights(path, _trained(4), key="k" * 64)
    assert path.read_bytes() == old
    assert list(tmp_path.iterdir()) == [path]


def test_truncated_or_damaged_files_are_detected(tmp_path):
    c = _trained(5)
    path = save_weights(tmp_path / "neural_t.pt", c, key="t" * 64)
    data = path.read_bytes()
    load_weights(path, "t" * 64)
    # truncated
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CorruptWeightsError, match="cannot be read"):
        load_weights(path, "t" * 64)
    # one flipped bit inside a weight tensor: only the digest can tell
    raw = c.identifier.W1.detach().numpy().tobytes()
    i = data.index(raw) + 3
    damaged = bytearray(data)
    damaged[i] ^= 0x01
    path.write_bytes(bytes(damaged))
    with pytest.raises(CorruptWeightsError, match="digest"):
        load_weights(path, "t" * 64)
    # not a weights file at all
    torch.save({"hello": 1}, path)
    with pytest.raises(CorruptWeightsError, match="not an"):
        load_weights(path, None)
    assert issubclass(CorruptWeightsError, ValueError)
    assert not issubclass(CorruptWeightsError, StaleWeightsError)


def test_stale_temporary_files_are_cleaned_fresh_ones_kept(tmp_path):
    d = tmp_path / "w"
    d.mkdir()
    old = d / ".neural_abc.pt.x1y2.tmp"
    fresh = d / ".neural_abc.pt.z3w4.tmp"
    other = d / "notes.tmp"
    for p in (old, fresh, other):
        p.write_bytes(b"partial")
    past = time.time() - 2 * W.STALE_TMP_S
    os.utime(old, (past, past))
    os.utime(other, (past, past))
    save_weights(d / "neural_abc.pt", _trained(6), key="a" * 64)
    assert not old.exists() and fresh.exists() and other.exists()
    assert clean_stale_tmp(d, older_than=-1.0) == [fresh]


def test_cache_key_is_unchanged_for_symmetric_limits():
    """Asymmetric limits are part of the key; symmetric ones hash as before they existed."""
    sym = NeuralDampingController(u_max=0.1)
    explicit = NeuralDampingController(u_max=0.1, u_min=-0.1)
    asym = NeuralDampingController(u_max=0.1, u_min=-0.03)
    assert "u_min" not in sym.config() and sym.config() == explicit.config()
    assert asym.config()["u_min"] == -0.03
    assert cache_key(sym.config()) != cache_key(asym.config())


def test_pretrained_controller_writes_to_the_user_cache_and_replaces_a_corrupt_file(heavy, tmp_path):
    params, op = heavy
    before = _package_data_digest()
    kw = dict(output="delta", input="M2", shipped=False)
    c = pretrained_controller(params, op, **kw)
    files = list((tmp_path / "cache" / "weights").glob("neural_*.pt"))
    assert len(files) == 1 and _package_data_digest() == before
    # it has the shipped file's name and key, and about its weights: pre-training is
    # deterministic on one machine (c2 below), but torch's and BLAS's kernels round
    # differently on other CPUs (measured: 4e-5 apart, AVX-512 Intel vs AMD EPYC)
    key = load_weights(files[0], None)["key"]
    shipped = load_controller(SHIPPED_DIR / files[0].name, key)
    np.testing.assert_allclose(c.controller.flat_numpy(), shipped.controller.flat_numpy(),
                               rtol=0, atol=1e-3)
    assert not np.array_equal(c.controller.flat_numpy(), 0 * c.controller.flat_numpy())
    # truncate it: detected, retrained, replaced atomically
    files[0].write_bytes(files[0].read_bytes()[:100])
    c2 = pretrained_controller(params, op, **kw)
    np.testing.assert_array_equal(c.controller.flat_numpy(), c2.controller.flat_numpy())
    load_weights(files[0], key)  # verifies again
    # save=False neither deletes nor writes
    files[0].write_bytes(b"junk")
    pretrained_controller(params, op, save=False, **kw)
    assert files[0].read_bytes() == b"junk"
    assert sorted(p.name for p in files[0].parent.iterdir()) == [files[0].name]
    assert _package_data_digest() == before


_WRITER = """
import sys
from owpp_model.controllers import NeuralDampingController
from owpp_model.controllers.pretrain import save_weights
c = NeuralDampingController(seed=int(sys.argv[2]))
print("ready", flush=True)
sys.stdin.readline()
for _ in range(40):
    save_weights(sys.argv[1], c, key="f" * 64)
"""


def test_two_processes_writing_one_key_never_corrupt_it(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "neural_ffffffffffffffff.pt"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER, str(path), str(s)], env=env,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for s in (1, 2)]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    for p in procs:  # start both together
        p.stdin.write("go\n")
        p.stdin.flush()
    expected = [NeuralDampingController(seed=s).identifier.flat_numpy() for s in (1, 2)]
    loads = 0
    while any(p.poll() is None for p in procs):
        if path.exists():
            got = load_controller(path, "f" * 64).identifier.flat_numpy()
            assert any(np.array_equal(got, e) for e in expected)
            loads += 1
    assert [p.wait() for p in procs] == [0, 0]
    assert loads > 0 and list(tmp_path.iterdir()) == [path]


def test_the_key_ignores_last_bit_differences_but_not_real_changes():
    """Derived floats differ in their last bits between CPUs' BLAS kernels; the shipped
    weights must be found on every CPU, and a changed parameter must still retrain."""
    assert cache_key({"f_mode": 0.1 + 0.2}) == cache_key({"f_mode": 0.3})
    x = 0.3459433921887531
    assert cache_key({"f_mode": x}) == cache_key({"f_mode": float(np.nextafter(x, 1.0))})
    assert cache_key({"Pw": 1.2}) != cache_key({"Pw": 1.20000000001})


def test_run_time_switches_reach_the_controller_from_the_shipped_weights(tmp_path) -> None:
    """pretrained_controller(..., adapt_identifier=False, adapt_controller=False) returns a
    controller that does not learn, also when its weights come from the shipped files (the
    switches are not part of the weights; they were dropped on load before)."""
    from owpp_model.controllers.pretrain import pretrained_controller

    op = om.solve_operating_point(om.SystemParams(), om.LIGHT)
    c = pretrained_controller(op.params, op, cache_dir=tmp_path, save=False,
                              adapt_identifier=False, adapt_controller=False)
    assert c.pretrain_info["source"] == "shipped"
    assert (c.adapt_identifier, c.adapt_controller) == (False, False)
    on = pretrained_controller(op.params, op, cache_dir=tmp_path, save=False)
    assert (on.adapt_identifier, on.adapt_controller) == (True, True)
