"""Atlas studies: local processes and a two-worker Dask LocalCluster give the same bits, a study
stopped after some chunks resumes without redoing them, the file describes itself, bad
arguments exit 2 with one line."""

from __future__ import annotations

import io
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from owpp_model.atlas import FaultSpec
from owpp_model.study import StudyArgumentError, StudyResumeError, StudySpec, load_study, run_study
from owpp_model.study.cli import main
from owpp_model.study.progress import TextProgress
from owpp_model.study.store import parts_dir

ROOT = Path(__file__).resolve().parents[1]

SPEC = StudySpec(n_x=4, n_y=3, x_range=(0.5, 1.0), y_range=(0.2, 0.45),
                 controllers=("none", "lead_lag_fixed", "lead_lag_redesigned"), transient=True,
                 fault=FaultSpec(t=0.2, t_end=2.0), cct_tol=0.05, cct_upper=0.4, chunk_cells=3)
"""4 x 3 cells in 4 chunks, one fault, 2 s runs (the last Pw row is past the modulation limit)."""


def _bits(ds: xr.Dataset) -> dict[str, bytes]:
    return {k: np.ascontiguousarray(v.values).tobytes() for k, v in ds.variables.items()}


def assert_same_bits(a: xr.Dataset, b: xr.Dataset) -> None:
    xr.testing.assert_identical(a, b)
    assert _bits(a) == _bits(b)


@pytest.fixture(scope="module")
def local(tmp_path_factory) -> xr.Dataset:
    out = tmp_path_factory.mktemp("local") / "atlas.nc"
    run = run_study(SPEC, out, workers=2)
    assert (run.computed, run.skipped, run.n_chunks) == (4, 0, 4)
    assert out.exists() and not parts_dir(out).exists()
    return run.dataset


def test_the_file_describes_the_study(local: xr.Dataset) -> None:
    ds = local
    assert ds.sizes == {"controller": 3, "Pw": 4, "P": 3}
    assert list(ds.controller.values) == list(SPEC.controllers)
    assert StudySpec.from_dict(json.loads(ds.attrs["spec_json"])) == SPEC
    assert ds.attrs["spec_digest"] == SPEC.digest() and ds.attrs["code_version"]
    assert ds.attrs["cct_tol_s"] == 0.05 and ds.attrs["param_Xd"] == SPEC.params.Xd
    assert ds.zeta_min.attrs["long_name"] and ds.cct_s.attrs["units"] == "s"
    feasible = ds.feasible.values
    assert feasible.any() and not feasible.all()
    assert (ds.limit.values[~feasible] != "").all() and (ds.limit.values[feasible] == "").all()
    assert np.isnan(ds.zeta_min.values[:, ~feasible]).all()
    cct = ds.cct_s.values[:, feasible]
    assert np.isfinite(cct).all() and (cct <= 0.4).all()
    assert set(np.unique(ds.status.values[:, feasible])) <= {"ok", "pole_slip", "diverged"}


def test_a_two_worker_dask_cluster_gives_the_same_bits(local: xr.Dataset, tmp_path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        run = run_study(SPEC, tmp_path / "dask.nc", scheduler=cluster.scheduler_address)
    assert run.computed == 4
    assert_same_bits(run.dataset, local)


class Stop(Exception):
    pass


def test_a_stopped_study_resumes_without_redoing_its_chunks(local: xr.Dataset, tmp_path) -> None:
    out = tmp_path / "atlas.nc"

    def stop_after_two(index: int, n_done: int, n_total: int) -> None:
        if n_done == 2:
            raise Stop

    with pytest.raises(Stop):
        run_study(SPEC, out, workers=1, on_chunk=stop_after_two)
    assert not out.exists()
    manifest = json.loads((parts_dir(out) / "manifest.json").read_text())
    assert len(manifest["done"]) == 2
    computed: list[int] = []
    run = run_study(SPEC, out, workers=1, on_chunk=lambda i, d, t: computed.append(i))
    assert (run.computed, run.skipped) == (2, 2)
    assert sorted(computed) == sorted(set(range(4)) - set(manifest["done"]))
    assert_same_bits(load_study(out), local)


def test_parts_of_another_study_are_not_mixed_in(tmp_path) -> None:
    out = tmp_path / "atlas.nc"
    small = StudySpec(n_x=2, n_y=2, x_range=(0.5, 0.9), y_range=(0.2, 0.4), chunk_cells=1)

    def stop(index: int, n_done: int, n_total: int) -> None:
        raise Stop

    with pytest.raises(Stop):
        run_study(small, out, workers=1, on_chunk=stop)
    other = StudySpec(n_x=2, n_y=2, x_range=(0.5, 0.9), y_range=(0.2, 0.4), chunk_cells=1, zeta=0.2)
    with pytest.raises(StudyResumeError, match="fresh"):
        run_study(other, out, workers=1)
    run = run_study(other, out, workers=1, fresh=True)
    assert (run.computed, run.skipped) == (4, 0) and run.dataset.attrs["zeta_target"] == 0.2


@pytest.mark.parametrize("argv, words", [
    (["--nx", "1"], ["--nx", "[2, 1000]"]),
    (["--x", "P", "--y", "P"], ["--y", "differ"]),
    (["--zeta", "1.5"], ["--zeta", "(0, 1)"]),
    (["--controllers", "none,neural_online"], ["--controllers", "lead_lag_redesigned"]),
    (["--cct-tol", "0"], ["--cct-tol", "(0, 0.1]"]),
    (["--dt", "0.003"], ["--dt", "0.005"]),
    (["--chunk", "0"], ["--chunk", "[1, 100000]"]),
    (["--workers", "0"], ["--workers", "[1, 1024]"]),
    (["--scheduler", "nowhere"], ["--scheduler", "tcp://host:8786"]),
    (["--nx", "many"], ["--nx", "[2, 1000]", "'many'"]),
    (["--cct-tol", "short"], ["--cct-tol", "(0, 0.1]"]),
    (["--base", "medium"], ["--base", "heavy", "light"]),
])
def test_bad_arguments_exit_2_with_one_line_naming_them(argv, words, capsys, tmp_path) -> None:
    try:
        code = main([*argv, "-o", str(tmp_path / "x.nc"), "--no-progress"])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("owpp-study: ")
    for w in words:
        assert w in err
    assert not (tmp_path / "x.nc").exists()


def test_the_command_writes_the_file(tmp_path, capsys) -> None:
    out = tmp_path / "cli.nc"
    assert main(["--nx", "3", "--ny", "2", "--workers", "1", "-o", str(out), "--no-progress"]) == 0
    assert "wrote" in capsys.readouterr().out
    ds = load_study(out)
    assert ds.sizes == {"controller": 4, "Pw": 3, "P": 2} and "cct_s" not in ds


def test_the_spec_refuses_values_out_of_range() -> None:
    with pytest.raises(StudyArgumentError) as exc:
        StudySpec(fault=FaultSpec(t=1.0, t_end=1.2)).check()
    assert exc.value.argument == "--t-end"


def test_the_progress_bar_counts_chunks() -> None:
    s = io.StringIO()
    bar = TextProgress(4, 1, stream=s)
    bar.update()
    bar.update(2)
    bar.close()
    lines = s.getvalue().splitlines()
    assert lines[0].startswith("atlas [") and "1/4 chunks" in lines[0]
    assert "4/4 chunks 100 %" in lines[-1]


def test_a_killed_command_resumes_and_equals_the_uninterrupted_run(tmp_path) -> None:
    """SIGKILL the command once two chunks are stored; the same command then computes the rest."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from owpp_model.study.cli import _parser, spec_from_args

    out = tmp_path / "killed.nc"
    argv = ["--nx", "4", "--ny", "3", "--x-range", "0.5", "1.0", "--y-range", "0.2", "0.45",
            "--controllers", "none,lead_lag_fixed", "--transient", "--fault-t", "0.2", "--t-end", "2.0",
            "--cct-tol", "0.01", "--cct-upper", "0.4", "--chunk", "1", "--workers", "1"]
    proc = subprocess.Popen([sys.executable, "-m", "owpp_model.study.cli", *argv, "-o", str(out),
                             "--no-progress"], env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    manifest = parts_dir(out) / "manifest.json"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if manifest.exists() and len(json.loads(manifest.read_text())["done"]) >= 2:
                break
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert not out.exists(), "the study finished before it could be killed"
    before = set(json.loads(manifest.read_text())["done"])
    assert 2 <= len(before) < 12
    run = run_study(spec_from_args(_parser().parse_args(argv)).check(), out, workers=1)
    assert (run.skipped, run.computed) == (len(before), 12 - len(before))
    whole = run_study(spec_from_args(_parser().parse_args(argv)).check(), tmp_path / "whole.nc",
                      workers=1)
    assert_same_bits(run.dataset, whole.dataset)


def test_the_console_script_points_at_the_study_cli() -> None:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["owpp-study"] == "owpp_model.study.cli:main"


def test_the_in_memory_atlas_equals_the_study_file(local: xr.Dataset) -> None:
    from owpp_model.atlas import small_signal_atlas

    m = small_signal_atlas(SPEC.params, SPEC.base, SPEC.options, n_x=4, n_y=3, x_range=(0.5, 1.0),
                           y_range=(0.2, 0.45), controllers=SPEC.controllers)
    np.testing.assert_array_equal(m.feasible, local.feasible.values)
    np.testing.assert_array_equal(m.limit, local.limit.values)
    np.testing.assert_allclose(m.zeta_min, local.zeta_min.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.em.real, local.em_re.values, rtol=0, atol=1e-12)
    diff = m.difference("lead_lag_redesigned", "lead_lag_fixed")
    assert diff.shape == (4, 3) and np.isnan(diff[~m.feasible]).all()
