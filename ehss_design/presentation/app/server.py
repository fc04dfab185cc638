"""Serve the design page with a Bokeh server on this machine (localhost unless told otherwise)."""

import logging
import socket
import sys
import time

from ehss_design.errors import InputError

__all__ = ["serve", "page_address", "warm_up", "DEFAULT_PORT", "DEFAULT_HOST"]

DEFAULT_PORT = 5006
DEFAULT_HOST = "127.0.0.1"
_LOCAL = ("127.0.0.1", "localhost", "::1")


def page_address(host: str, port: int) -> str:
    """The page's URL."""
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


def _check_free(host: str, port: int) -> None:
    """Refuse a port another program listens on, before anything is started (an InputError naming ``--port``)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError as exc:
            if exc.errno in (98, 48, 10048):    # address in use (Linux, macOS, Windows)
                raise InputError("--port", port, f"is in use on {host}; give another with --port") from None
            raise InputError("--host", host, f"cannot be served on: {exc.strerror or exc}") from None


def warm_up(design) -> float:
    """Load the compiled kernels of the design's controller and import the analyses once [s].

    Done before the page is served, so that the first change a user makes
    costs what every later one does.
    """
    from ehss_design.presentation.app.session import compute_stages
    from ehss_design.simulation import engine

    start = time.perf_counter()
    engine.warm_up([design.controller])
    for _ in compute_stages(design):
        pass
    return time.perf_counter() - start


def serve(design, *, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, open_browser: bool = True,
          out=None) -> None:
    """Serve the design page for ``design`` at ``http://host:port/`` until interrupted (Ctrl-C).

    Parameters
    ----------
    design : Design
        The starting point of every tab opened on the page.
    host : str
        The address to listen on; the default ``127.0.0.1`` serves this
        machine only. Any other address makes the page reachable from the
        network: it has no authentication, and its buttons write files.
    port : int
    open_browser : bool
        Open the page in the default browser once it is served.
    out : file, optional
        Where the address and the log lines go (default stderr).
    """
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from ehss_design.presentation.app.page import DesignPage

    out = out or sys.stderr
    _check_free(host, port)
    handler = logging.StreamHandler(out)
    handler.setFormatter(logging.Formatter("ehss-design app: %(message)s"))
    logger = logging.getLogger("ehss_design.app")
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    address = page_address(host, port)
    scope = "this machine only (--host to serve others)" if host in _LOCAL else \
        "the network: anyone who reaches it can change and write files"
    print(f"ehss-design app: design {design.name}: loading the kernels and computing the first views ...",
          file=out, flush=True)
    seconds = warm_up(design)

    def make_document(doc):
        DesignPage(doc, design, address=address)

    origins = [f"{h}:{port}" for h in (host, "localhost", "127.0.0.1")]
    server = Server({"/": Application(FunctionHandler(make_document))}, address=host, port=port,
                    allow_websocket_origin=origins, num_procs=1)
    server.start()
    print(f"ehss-design app: serving {address} for {scope}; ready in {seconds:.1f} s; Ctrl-C stops it",
          file=out, flush=True)
    if open_browser:
        server.io_loop.add_callback(server.show, "/")
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        print("ehss-design app: stopped", file=out, flush=True)
    finally:
        server.stop()
        logger.removeHandler(handler)
