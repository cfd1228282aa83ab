"""``owpp-dash``: start the dashboard's web server.

Usage::

    owpp-dash                      # http://127.0.0.1:8080
    owpp-dash --port 0             # any free port (printed)
    owpp-dash --host 0.0.0.0       # reachable from other machines (no authentication!)

The line ``owpp-dash serving at http://HOST:PORT`` is printed (and flushed)
once the server accepts connections; PORT is the port actually taken (viser
moves to the next free one when the requested port is busy). Ctrl-C or
SIGTERM stop the server cleanly with exit code 0; bad arguments print a
message and exit with code 2; an address this machine does not have prints a
message and exits with code 1. Binding anything but a loopback address prints
a warning naming the address and the lack of authentication.
"""

from __future__ import annotations

import argparse
import ipaddress
import signal
import sys
import threading
import time
from collections.abc import Sequence

__all__ = ["main", "build_parser"]


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 0..65535, got {value}")
    return value


def _host(text: str) -> str:
    if text == "localhost":
        return text
    try:
        ipaddress.ip_address(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"host must be an IP address such as 127.0.0.1 or 0.0.0.0, got {text!r}"
        ) from None
    return text


def _origin(text: str) -> str:
    from owpp_dash.server.origin import normalise_origin

    try:
        return normalise_origin(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``owpp-dash``.

    Returns
    -------
    argparse.ArgumentParser
        Parser; ``parse_args`` exits with code 2 and a message on bad input.
    """
    p = argparse.ArgumentParser(
        prog="owpp-dash",
        description="Interactive damping analysis of a synchronous generator with an "
        "offshore wind farm behind a VSC-HVDC link (viser dashboard).",
    )
    p.add_argument("--host", type=_host, default="127.0.0.1",
                   help="address to bind (default 127.0.0.1; the server has no "
                        "authentication, bind 0.0.0.0 only on a trusted network)")
    p.add_argument("--port", type=_port, default=8080,
                   help="port to serve on (default 8080; 0 picks a free one; a busy "
                        "port makes the server take the next free one)")
    p.add_argument("--animate-idle", action="store_true",
                   help="keep the 3D diagram's turbines and power flows moving when no run "
                        "plays back (smooth with a GPU; slows browsers that render WebGL "
                        "in software)")
    p.add_argument("--allow-origin", action="append", default=[], type=_origin,
                   metavar="URL",
                   help="also accept browser sessions from pages served by this origin, "
                        "e.g. https://lab.example.org (repeatable; for deliberate embedding "
                        "only: by default only pages served by this server may connect)")
    p.add_argument("--stock-client", action="store_true",
                   help="serve viser's own single-file page instead of the unpacked copy in "
                        "the per-user cache (slower to start; see owpp_dash.server.served_client)")
    p.add_argument("--verbose", action="store_true", help="viser's own log output")
    return p


def check_bindable(host: str, port: int) -> int:
    """Bind ``host`` once (on ``port``, or any port if it is busy or 0) and return a free port.

    viser retries a failing bind for ever and then waits without a timeout, so
    an address this machine does not have must be refused here, first.

    Parameters
    ----------
    host : str
        An IP address or ``"localhost"``.
    port : int
        The requested port; 0 for any.

    Returns
    -------
    int
        ``port`` if it is free (0 becomes the free port found), else ``port``
        unchanged (viser then moves to the next free one).

    Raises
    ------
    OSError
        If the address cannot be bound at all (not an address of this machine).
    """
    import errno
    import socket

    addr = "127.0.0.1" if host == "localhost" else host
    family = socket.AF_INET6 if ":" in addr else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((addr, port))
            return s.getsockname()[1]
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE:
                raise
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((addr, 0))          # the address works; only the port is taken
    return port


def exposure_warning(host: str, port: int) -> str | None:
    """The warning printed when the server is reachable from other machines, else None."""
    if host == "localhost" or ipaddress.ip_address(host).is_loopback:
        return None
    where = "every network interface" if ipaddress.ip_address(host).is_unspecified else host
    return (f"owpp-dash: WARNING: listening on {where} ({host}), port {port}: anyone who can "
            "reach this machine there can open and drive the dashboard; it has no "
            "authentication. Bind 127.0.0.1 (the default) unless the network is trusted.")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the dashboard until Ctrl-C or SIGTERM.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0 after a clean stop, 1 if the server failed to start.
        Bad arguments exit with code 2 (argparse).
    """
    args = build_parser().parse_args(argv)
    try:
        port = check_bindable(args.host, args.port)
    except OSError as exc:
        print(f"owpp-dash: cannot serve on {args.host}: it is not an address of this machine "
              f"({exc.strerror or exc}). Use 127.0.0.1, 0.0.0.0 or one of this machine's "
              "addresses.", file=sys.stderr)
        return 1

    stop = threading.Event()

    def _on_signal(signum: int, _frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)

    t0 = time.perf_counter()
    from owpp_dash.server.app import DashboardApp

    try:
        app = DashboardApp(host=args.host, port=port, verbose=args.verbose,
                           animate_idle=args.animate_idle,
                           allow_origins=tuple(args.allow_origin),
                           stock_client=args.stock_client)
    except OSError as exc:
        print(f"owpp-dash: cannot start the server on {args.host}:{port}: {exc}",
              file=sys.stderr)
        return 1
    shown_host = "127.0.0.1" if args.host in ("0.0.0.0", "localhost") else args.host
    print(f"owpp-dash serving at http://{shown_host}:{app.port} "
          f"(started in {time.perf_counter() - t0:.2f} s; Ctrl-C to stop)", flush=True)
    warning = exposure_warning(args.host, app.port)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        app.close()
    print("owpp-dash stopped", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
