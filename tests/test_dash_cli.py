"""The ``owpp-dash`` command: arguments, start-up time, clean shutdown."""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from owpp_dash.cli import build_parser, main

_spec = importlib.util.spec_from_file_location(
    "owpp_dash_browser_conftest", Path(__file__).parent / "browser" / "conftest.py")
assert _spec is not None and _spec.loader is not None
_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_conftest)
DashServer = _conftest.DashServer


@pytest.mark.parametrize("argv", [["--port", "abc"], ["--port", "70000"], ["--port", "-1"],
                                  ["--host", "not-a-host"], ["--bogus"],
                                  ["--allow-origin", "lab.example.org"]])
def test_bad_arguments_exit_2_with_a_message(argv: list[str], capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "owpp-dash" in err and "error" in err


def test_defaults() -> None:
    args = build_parser().parse_args([])
    assert args.host == "127.0.0.1" and args.port == 8080


def _get(url: str) -> int:
    with urllib.request.urlopen(url, timeout=5) as r:
        return int(r.status)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serves_and_stops_cleanly(sig: int) -> None:
    # The start-up budget (<= 3 s) is measured by benchmarks/bench_browser_latency.py, not here.
    srv = DashServer()
    try:
        assert _get(srv.url) == 200
        srv.proc.send_signal(sig)
        code = srv.proc.wait(10)
    finally:
        srv.stop()
    assert code == 0, srv.log_text()
    assert "owpp-dash stopped" in srv.log_text()
    assert "Traceback" not in srv.log_text()


def test_busy_port_prints_the_port_actually_taken() -> None:
    first = DashServer()
    try:
        port = int(first.url.rsplit(":", 1)[1])
        exe = Path(sys.executable).with_name("owpp-dash")
        proc = subprocess.Popen([str(exe), "--port", str(port)], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        try:
            t0 = time.time()
            line = ""
            assert proc.stdout is not None
            while time.time() - t0 < 20:
                line = proc.stdout.readline()
                if "serving at" in line:
                    break
            assert "serving at" in line
            taken = int(line.split("serving at http://")[1].split(":")[1].split()[0])
            assert taken != port
            assert _get(f"http://127.0.0.1:{taken}") == 200
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(10)
    finally:
        first.stop()


def test_an_address_this_machine_does_not_have_exits_1_at_once(capsys) -> None:
    """192.0.2.1 (TEST-NET-1, RFC 5737) is never a local address: viser would retry the bind
    and then wait for ever, ignoring SIGTERM; the command refuses it first (issue 13)."""
    t0 = time.perf_counter()
    assert main(["--host", "192.0.2.1", "--port", "0"]) == 1
    assert time.perf_counter() - t0 < 30.0        # not the bind's endless retry
    err = capsys.readouterr().err
    assert "192.0.2.1" in err and "not an address of this machine" in err


def test_binding_every_interface_warns_that_there_is_no_authentication() -> None:
    from owpp_dash.cli import exposure_warning

    assert exposure_warning("127.0.0.1", 8080) is None
    assert exposure_warning("localhost", 8080) is None
    assert exposure_warning("::1", 8080) is None
    w = exposure_warning("0.0.0.0", 8123)
    assert w is not None and "every network interface" in w and "8123" in w
    assert "no authentication" in w
    w = exposure_warning("10.1.2.3", 8080)
    assert w is not None and "10.1.2.3" in w and "every network" not in w
