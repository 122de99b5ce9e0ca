"""Serving the explorer on 127.0.0.1 (``castor-tsypkin explore``)."""
from __future__ import annotations

import errno
import socket
import sys
import threading

__all__ = ["serve", "make_server", "free_port", "check_port", "DEFAULT_PORT", "HOST"]

#: the only address the explorer listens on
HOST = "127.0.0.1"
#: port used when none is given (Bokeh's); ``0`` picks a free one
DEFAULT_PORT = 5006


def free_port(host=HOST) -> int:
    """A port that is free now.

    Parameters
    ----------
    host : str
        The address to bind.

    Returns
    -------
    int
        The port the OS picked for a socket bound to ``(host, 0)``.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def check_port(port) -> int:
    """Check a port number.

    Parameters
    ----------
    port : int

    Returns
    -------
    int
        ``port``.

    Raises
    ------
    ValueError
        Unless ``port`` is an integer 0-65535.
    """
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"port must be an integer 0-65535 (0: a free one), got {port!r}")
    return port


def make_server(app_factory, port=DEFAULT_PORT, title="castor-tsypkin explorer"):
    """A Bokeh server, not started, listening on 127.0.0.1 only.

    Parameters
    ----------
    app_factory : callable
        Builds the page (a Panel object) of each browser session.
    port : int
        ``0`` picks a free port.
    title : str
        Title of the page.

    Returns
    -------
    bokeh.server.server.Server
        Its websocket accepts the pages of ``127.0.0.1:PORT`` and ``localhost:PORT``.

    Raises
    ------
    ValueError
        For a bad port, or one in use.
    """
    from panel.io.server import get_server

    port = check_port(port)
    tries = 5 if port == 0 else 1
    for attempt in range(tries):
        p = free_port() if port == 0 else port
        origins = [f"{HOST}:{p}", f"localhost:{p}"]
        try:
            return _keeping_sigint(get_server, app_factory, port=p, address=HOST,
                                   websocket_origin=origins, show=False, start=False,
                                   title=title, location=False)
        except OSError as exc:
            if exc.errno != errno.EADDRINUSE:
                raise
            if attempt == tries - 1:
                raise ValueError(f"port {p} is in use on {HOST} (--port 0 picks a free "
                                 f"one)") from None
    raise AssertionError("unreachable")  # pragma: no cover


def _keeping_sigint(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` with the SIGINT handler it finds kept: Panel's
    ``get_server`` installs one that stops the server quietly (status 0), where Ctrl-C
    must end the command with status 130 and one line (the CLI's handler)."""
    import signal

    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGINT) if main else None
    try:
        return fn(*args, **kwargs)
    finally:
        if main and previous is not None:
            signal.signal(signal.SIGINT, previous)


def serve(app_factory, port=DEFAULT_PORT, open_browser=True, out=None):
    """Serve the page on 127.0.0.1 until Ctrl-C (``KeyboardInterrupt`` propagates).

    Parameters
    ----------
    app_factory : callable
        Builds the page of each browser session.
    port : int
        Port on 127.0.0.1; ``0`` picks a free one.
    open_browser : bool
        Open the page in the default browser (:mod:`webbrowser`, from a thread).
    out : file, optional
        Where the URL goes, as the first line, flushed at once (default standard
        output).

    Raises
    ------
    ValueError
        For a bad port, or one in use.
    """
    server = make_server(app_factory, port)
    url = f"http://{HOST}:{server.port}/"
    out = sys.stdout if out is None else out
    print(url, file=out, flush=True)
    if open_browser:
        import webbrowser

        # a console browser or $BROWSER may wait for its window: never on this thread
        threading.Thread(target=webbrowser.open, args=(url,), daemon=True).start()
    server.start()
    server.io_loop.start()
