"""``owpp-pretrain`` checks its arguments before it computes or writes anything (issue 13,
defect 10): exit 2 and one line naming the argument and its range, or exit 1 and one line
for a weights file that cannot be written; never a traceback, never a file."""

from __future__ import annotations

from pathlib import Path

import pytest

from owpp_model.controllers.pretrain import cli


def _files(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.is_file()]


BAD = [
    (["--input", "XX"], "--input", "one of M1"),
    (["--output", "nope"], "--output", "one of delta"),
    (["--input", "M1"], "--input", "cannot act on the EM mode"),
    (["--input", "Qw", "--condition", "light"], "--input", "inputs that can: "),
    (["--n-cascade", "-3"], "--n-cascade", ">= 1"),
    (["--n-cascade", "0"], "--n-cascade", ">= 1"),
    (["--eta-id", "inf"], "--eta-id", "finite number > 0"),
    (["--eta-id", "0"], "--eta-id", "finite number > 0"),
    (["--eta-co", "nan"], "--eta-co", "finite number > 0"),
    (["--eta-co", "-0.1"], "--eta-co", "finite number > 0"),
    (["--u-max", "-1"], "--u-max", "finite number > 0"),
    (["--u-max", "inf"], "--u-max", "finite number > 0"),
    (["--plant", "no_such_module:f"], "--plant", "cannot load"),
    (["--plant", "nocolon"], "--plant", "'module:function'"),
    (["--Td", "0.015"], "--Td", "whole number of sample periods Ts = 10 ms"),
    (["--Td", "-0.02"], "--Td", "a number ≥ 0 s"),
    (["--Td", "nan"], "--Td", "a number ≥ 0 s"),
]


@pytest.mark.parametrize(("args", "name", "range_text"), BAD, ids=[" ".join(b[0]) for b in BAD])
def test_a_bad_argument_is_one_line_naming_it_exit_2_and_nothing_written(
        args: list[str], name: str, range_text: str, tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("OWPP_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "w.pt"
    assert cli.main([*args, "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("owpp-pretrain: error: argument " + name)
    assert range_text in lines[0] and "Traceback" not in cap.err and cap.out == ""
    assert _files(tmp_path) == []


def test_an_unwritable_out_is_one_line_and_exit_1_before_any_training(
        tmp_path: Path, monkeypatch, capsys) -> None:
    """A path under a regular file cannot be made, even by root (CI runs as root)."""
    blocker = tmp_path / "afile"
    blocker.write_text("x", encoding="utf-8")
    called: list[int] = []
    monkeypatch.setattr(cli, "pretrain", lambda *a, **k: called.append(1))
    assert cli.main(["--plant", "toy", "--out", str(blocker / "out" / "w.pt")]) == 1
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("owpp-pretrain: error: cannot write the "
                                                   "weights to")
    assert str(blocker) in lines[0] and "Traceback" not in cap.err
    assert called == []                               # no minutes of training for nothing
    assert _files(tmp_path) == [blocker]


def test_the_delay_defaults_to_the_pair_s_and_is_settable(tmp_path: Path, monkeypatch,
                                                          capsys) -> None:
    """``--plant model``: δ → M2 pre-trains with 20 ms unless ``--Td`` says otherwise; the
    delay reaches the pre-training (its controller and so the key)."""
    seen: list[float] = []

    class Stop(Exception):
        pass

    def fake(problem, **kw):
        seen.append(kw.get("Td", problem.controller_defaults["Td"]))
        raise Stop

    monkeypatch.setattr(cli, "pretrain", fake)
    for args in ([], ["--Td", "0"], ["--Td", "0.05"]):
        with pytest.raises(Stop):
            cli.main(["--out", str(tmp_path / "w.pt"), *args])
    assert seen == [0.02, 0.0, 0.05]
