"""The ``owpp-report`` command (issue 3; owpp_dash.report since issue 10): runs, writes valid
pages under --out only, numbers match the library, figures come from owpp_dash.figures."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

import owpp_model as om
from owpp_dash import report
from owpp_model.analysis.selection import rescale
from owpp_model.analysis.sweep import sweep
from owpp_model.analysis.sweep_ranges import wind_ramp

P0 = om.SystemParams()


class _Collector(HTMLParser):
    """Collects tags, links and script sources; raises on nothing, records structure."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.links: list[str] = []
        self.script_src: list[str] = []
        self.depth = 0

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        a = dict(attrs)
        if tag == "a" and "href" in a:
            self.links.append(a["href"])
        if tag == "script" and a.get("src"):
            self.script_src.append(a["src"])


def parse(path: Path) -> _Collector:
    c = _Collector()
    c.feed(path.read_text(encoding="utf-8"))
    c.close()
    return c


def strict_json(path: Path):
    def no_constants(name):
        raise ValueError(f"non-standard JSON constant {name} in {path.name}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=no_constants)


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = report.main(["--out", str(out), "--quick"])
    return out, code


def test_quick_report_writes_every_page_index_and_summary(quick_report):
    out, code = quick_report
    assert code == 0
    keys = [s.key for s in report.SECTIONS]
    for name in ("index.html", "summary.json", *(f"{k}.html" for k in keys)):
        assert (out / name).is_file(), name
    idx = parse(out / "index.html")
    for k in keys:
        assert f"{k}.html" in idx.links
    assert "summary.json" in idx.links
    for k in keys:
        doc = parse(out / f"{k}.html")
        assert doc.tags[:2] == ["html", "head"]
        assert "index.html" in doc.links
        assert not doc.script_src, "pages must not load scripts from anywhere (offline viewing)"


def test_plot_pages_embed_plotly_and_their_data(quick_report):
    out, _ = quick_report
    for k in ("fig9", "fig10", "options", "sweep_pw", "sweep_p", "root_locus"):
        text = (out / f"{k}.html").read_text(encoding="utf-8")
        assert "plotly.js v" in text and "cdn.plot.ly" not in text.split("plotly.js v")[0]
        assert text.count("Plotly.newPlot") >= 1


def test_summary_numbers_equal_a_direct_computation(quick_report):
    out, _ = quick_report
    s = strict_json(out / "summary.json")
    assert s["quick"] is True and s["failed"] == []
    n = s["n_sweep"]
    for cname, cond in (("light", om.LIGHT), ("heavy", om.HEAVY)):
        lin = om.linearize(om.solve_operating_point(P0, cond))
        modes = om.modal_analysis(lin)
        meas = om.pbh_measures(lin, modes.em, modes)
        f9 = s["sections"]["fig9"][cname]
        f10 = s["sections"]["fig10"][cname]
        assert f9["inputs"] == list(meas.inputs)
        np.testing.assert_allclose(f9["controllability"], meas.controllability, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(f9["ctrl_geom"], meas.ctrl_geom, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(f10["observability"], meas.observability, rtol=1e-12)
        np.testing.assert_allclose(f10["residue_abs"], np.abs(meas.residues), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(f9["mode"], [modes.em.real, modes.em.imag], rtol=1e-12)
        assert f9["em_damping"] == pytest.approx(modes.damping[modes.em_index], rel=1e-12)
        # the sweep section equals a sweep computed here
        pw, qw = wind_ramp(cond, n)
        sw = sweep(P0, cond, Pw=pw, Qw=qw)
        d = s["sections"]["sweep_pw"][cname]
        np.testing.assert_allclose(d["x"], pw, rtol=0, atol=0)
        np.testing.assert_allclose(d["em_re"], sw.em.real, rtol=1e-12)
        np.testing.assert_allclose(d["controllability"], sw.controllability, rtol=1e-12, atol=1e-15)
        # the ranking section's best paper pair is the product maximiser
        best = s["sections"]["ranking"][cname]["paper"]["pairs"][0]
        prod = np.outer(meas.observability, meas.controllability)
        j, i = np.unravel_index(np.argmax(prod), prod.shape)
        assert best == [meas.inputs[i], meas.outputs[j]]


def test_summary_marks_infeasible_sweep_points_with_reasons(quick_report):
    out, _ = quick_report
    s = strict_json(out / "summary.json")
    heavy = s["sections"]["sweep_p"]["heavy"]
    feas = heavy["feasible"]
    assert len(feas) == s["n_sweep"] and not all(feas) and any(feas)
    for k, ok in enumerate(feas):
        if ok:
            assert heavy["errors"][k] == "" and heavy["em_re"][k] is not None
        else:
            assert heavy["errors"][k] and heavy["em_re"][k] is None
            assert all(v is None for v in heavy["controllability"][k])


def test_option_section_shows_the_structural_zeros_and_their_removal(quick_report):
    out, _ = quick_report
    opt = strict_json(out / "summary.json")["sections"]["options"]["light"]
    cp = opt["machine frame, constant-power wind"]
    ci = opt["machine frame, constant-impedance wind"]
    for d, expect_m1 in ((cp, False), (ci, True)):
        assert ("M1" in d["ranking_inputs"]) is expect_m1
        assert "delta1" not in d["ranking_inputs"]
    # the degrees variant is the same model with the angle inputs rescaled
    lin = om.linearize(om.solve_operating_point(P0, om.LIGHT))
    m = om.modal_analysis(lin)
    deg = om.pbh_measures(rescale(lin, inputs={"delta1": np.pi / 180, "delta2": np.pi / 180}), m.em)
    np.testing.assert_allclose(cp["controllability_angles_deg"], deg.controllability, rtol=1e-10,
                               atol=1e-12)
    assert cp["ranking_inputs_angles_deg"][-1] == "delta2"


def test_dc_link_section_matches_a_model_with_that_capacitance(quick_report):
    import dataclasses

    out, _ = quick_report
    dc = strict_json(out / "summary.json")["sections"]["dc_link"]
    assert set(dc) == {f"{c:g}" for c in report.CDC_VALUES}
    for key in ("1", "0.01"):
        p = dataclasses.replace(P0, Cdc=float(key))
        lin = om.linearize(om.solve_operating_point(p, om.LIGHT))
        m = om.modal_analysis(lin)
        meas = om.pbh_measures(lin, m.em, m)
        r = np.abs(meas.residues[meas.outputs.index("omega")])
        np.testing.assert_allclose(dc[key]["residue_omega_abs"], r, rtol=1e-12, atol=1e-15)
        assert dc[key]["stored_energy_s"] == pytest.approx(float(key) * 4 / 3)


def test_only_runs_the_chosen_sections(tmp_path):
    assert report.main(["--out", str(tmp_path), "--only", "fig10,ranking", "--points", "5"]) == 0
    s = strict_json(tmp_path / "summary.json")
    assert set(s["sections"]) == {"fig10", "ranking"}
    assert not (tmp_path / "fig9.html").exists()


def test_directory_mode_writes_plotly_once(tmp_path):
    assert report.main(["--out", str(tmp_path), "--only", "fig9,fig10", "--plotlyjs", "directory"]) == 0
    assert (tmp_path / "plotly.min.js").is_file()
    assert (tmp_path / "fig9.html").stat().st_size < 500_000
    assert parse(tmp_path / "fig9.html").script_src == ["plotly.min.js"]


@pytest.mark.parametrize("argv, needle", [
    (["--quick"], "--out"),
    (["--out", "X", "--only", "fig99"], "unknown section"),
    (["--out", "X", "--only", ","], "unknown section"),
    (["--out", "X", "--points", "1"], "--points"),
    (["--out", "X", "--frame", "sideways"], "invalid choice"),
    (["--out", "X", "--bogus"], "unrecognized"),
])
def test_bad_arguments_exit_with_code_2_and_a_message(argv, needle, tmp_path, capsys):
    argv = [str(tmp_path / "r") if a == "X" else a for a in argv]
    with pytest.raises(SystemExit) as e:
        report.main(argv)
    assert e.value.code == 2
    assert needle in capsys.readouterr().err


def test_out_that_is_a_file_is_rejected(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    with pytest.raises(SystemExit) as e:
        report.main(["--out", str(f)])
    assert e.value.code == 2 and "not a directory" in capsys.readouterr().err


def test_list_prints_the_registry(capsys):
    assert report.main(["--list"]) == 0
    out = capsys.readouterr().out
    for s in report.SECTIONS:
        assert s.key in out


def test_an_added_section_runs_and_a_failing_one_is_reported(tmp_path):
    """Sections are an explicit sequence: a caller extends it without touching the registry."""
    calls = []

    def _extra(ctx: report.ReportContext) -> report.SectionResult:
        calls.append(ctx.n_sweep)
        return report.SectionResult([], {"value": np.float64(1.5), "nan": float("nan")}, "extra")

    def _broken(ctx: report.ReportContext) -> report.SectionResult:
        raise RuntimeError("boom")

    registry_before = report.SECTIONS
    extended = (*report.SECTIONS, report.Section("t_extra", "A test section", _extra),
                report.Section("t_broken", "A failing section", _broken))
    with pytest.raises(report.DuplicateSectionError, match="already registered"):
        report.main(["--list"], sections=(*extended, report.Section("t_extra", "again", _extra)))
    with pytest.raises(report.DuplicateSectionError, match="already registered"):
        report.run_report(report.ReportContext(out=tmp_path / "dup"), sections=(*extended, extended[-1]))
    assert not (tmp_path / "dup").exists()
    code = report.main(["--out", str(tmp_path), "--only", "t_extra,t_broken", "--points", "3"],
                       sections=extended)
    assert code == 1 and calls == [3]
    s = strict_json(tmp_path / "summary.json")
    assert s["sections"]["t_extra"] == {"value": 1.5, "nan": None}
    assert s["failed"] == ["t_broken"] and "boom" in s["errors"]["t_broken"]
    assert "failed" in (tmp_path / "index.html").read_text(encoding="utf-8")
    assert report.SECTIONS is registry_before and "t_extra" not in [x.key for x in report.SECTIONS]


def test_the_registry_is_one_explicit_tuple_without_duplicates():
    assert isinstance(report.SECTIONS, tuple)
    keys = [s.key for s in report.SECTIONS]
    assert len(set(keys)) == len(keys)
    assert keys[:2] == ["fig9", "fig10"] and "time_domain" in keys
    with pytest.raises(report.DuplicateSectionError):
        from owpp_dash.report.context import check_sections
        check_sections((report.SECTIONS[0], report.SECTIONS[0]))
    with pytest.raises(report.UnknownSectionError, match="fig99"):
        from owpp_dash.report.runner import select_sections
        select_sections(report.SECTIONS, ["fig99"])


def test_the_console_script_points_at_the_report_cli():
    import tomllib
    from importlib import import_module

    scripts = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]["scripts"]
    module, func = scripts["owpp-report"].split(":")
    assert module == "owpp_dash.report.cli"
    assert getattr(import_module(module), func) is report.main


def test_console_script_shows_progress(tmp_path):
    # ``python -m owpp_dash.report`` runs the same main() as the console script (checked above);
    # the installed script itself may point at an older install of the package.
    cmd = [sys.executable, "-m", "owpp_dash.report"]
    r = subprocess.run([*cmd, "--out", str(tmp_path), "--only", "fig9,root_locus", "--quick"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path,
                       env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[1])})
    assert r.returncode == 0, r.stderr
    assert re.search(r"\[1/2\] fig9: .* done in [0-9.]+ s", r.stderr)
    assert re.search(r"\[2/2\] root_locus: .* done", r.stderr)
    assert "summary.json" in r.stderr


def test_fig9_draws_the_computed_measures_with_the_dashboard_bar_builder(tmp_path):
    from owpp_dash.figures import INPUT_LABELS
    from owpp_dash.report.measures import measure_figure

    fig, _ = measure_figure("ctrl", report.ReportContext(out=tmp_path))
    lin = om.linearize(om.solve_operating_point(P0, om.HEAVY))
    modes = om.modal_analysis(lin)
    meas = om.pbh_measures(lin, modes.em, modes)
    heavy_sigma = next(t for t in fig["data"] if t["name"] == "heavy" and t["yaxis"] == "y")
    assert heavy_sigma["x"] == [INPUT_LABELS[n] for n in meas.inputs]
    expect = [None if v < report.ZERO_TOL else v for v in meas.controllability]
    assert [v is None for v in heavy_sigma["y"]] == [v is None for v in expect]
    np.testing.assert_allclose([v for v in heavy_sigma["y"] if v is not None],
                               [v for v in expect if v is not None], rtol=1e-12)
    assert {t["yaxis"] for t in fig["data"]} == {"y", "y2", "y3"}    # three panels, one builder


def test_the_report_writes_only_under_out(tmp_path, monkeypatch):
    """Pages, plotly.min.js, index and summary go under --out; nothing in the cwd or the package."""
    data_dir = Path(om.__file__).parent / "data"
    before = sorted(p.name for p in data_dir.iterdir())
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    out = tmp_path / "out"
    assert report.main(["--out", str(out), "--only", "fig9,sweep_pw,scaling", "--points", "3",
                        "--plotlyjs", "directory"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "fig9.html", "index.html", "plotly.min.js", "scaling.html", "summary.json", "sweep_pw.html"]
    assert list(cwd.iterdir()) == []
    assert sorted(p.name for p in data_dir.iterdir()) == before
    from owpp_dash.report.html import write_text
    with pytest.raises(ValueError, match="directly under --out"):
        write_text(out, "../escape.html", "x")


def _tiny(ctx: report.ReportContext) -> report.SectionResult:
    (ctx.out / "tiny.html").write_text("<p>new</p>", encoding="utf-8")
    return report.SectionResult(["tiny.html"], {"run": "new"}, "tiny")


def test_a_run_killed_midway_leaves_the_previous_report_whole(tmp_path):
    """The report is built in a sibling directory and swapped in at the end (issue 13 item 6)."""
    out = tmp_path / "out"
    reg = (report.Section("tiny", "Tiny", _tiny),)
    assert report.main(["--out", str(out), "--points", "3"], sections=reg) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def _killed(ctx: report.ReportContext) -> report.SectionResult:
        (ctx.out / "tiny.html").write_text("<p>half</p>", encoding="utf-8")
        raise KeyboardInterrupt       # what a Ctrl-C or a kill does midway

    with pytest.raises(KeyboardInterrupt):
        report.main(["--out", str(out), "--points", "3"],
                    sections=(report.Section("tiny", "Tiny", _tiny),
                              report.Section("killed", "Killed", _killed)))
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]     # no staging left


def test_stale_staging_of_a_dead_run_is_removed_and_a_foreign_directory_is_refused(
        tmp_path, capsys):
    out = tmp_path / "out"
    stale = tmp_path / ".out.partial-999999999"        # a pid that cannot be running
    stale.mkdir()
    (stale / "fig9.html").write_text("old half", encoding="utf-8")
    reg = (report.Section("tiny", "Tiny", _tiny),)
    assert report.main(["--out", str(out), "--points", "3"], sections=reg) == 0
    assert not stale.exists()
    mine = tmp_path / "my-notes"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious", encoding="utf-8")
    assert report.main(["--out", str(mine), "--points", "3"], sections=reg) == 2
    assert "holds no owpp-report output" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["thesis.tex"]


def test_an_unwritable_out_is_a_message_and_exit_1_not_a_traceback(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("x", encoding="utf-8")
    reg = (report.Section("tiny", "Tiny", _tiny),)
    assert report.main(["--out", str(blocker / "sub"), "--points", "3"], sections=reg) == 1
    err = capsys.readouterr().err
    assert "cannot write the report" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert f"{blocker} is a file, not a directory" in err
    assert [p.name for p in tmp_path.iterdir()] == ["a-file"]          # nothing written


def test_the_vector_controlled_inverter_report_skips_the_paper_m2_studies_and_says_why(tmp_path):
    out = tmp_path / "vec"
    assert report.main(["--out", str(out), "--quick", "--frame", "vector",
                        "--only", "fig9,fig10,time_domain"]) == 0
    s = strict_json(out / "summary.json")
    assert s["options"]["converter_control"] == "vector" and s["failed"] == []
    assert set(s["not_applicable"]) == {"fig10", "time_domain"}
    assert "not inputs of the vector-controlled inverter" in s["not_applicable"]["fig10"]
    assert "iq_sup" in json.dumps(s["sections"]["fig9"])            # its inputs are ranked
