"""Run the application on a local socket with uvicorn (``rodopt serve``)."""

import socket
import sys
import threading
import webbrowser

from ..errors import InputError
from .app import LOCAL_HOSTS, create_app

__all__ = ["serve", "is_local"]


def is_local(host):
    """Whether ``host`` is reachable from this machine only (loopback)."""
    return host in LOCAL_HOSTS or host.startswith("127.")


def _listen(host, port):
    """A listening socket on ``host:port``; InputError naming --host or --port."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InputError(f"--host: cannot resolve {host!r} ({exc.strerror})") from None
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
        sock.listen(128)
    except OSError as exc:
        sock.close()
        raise InputError(f"--port: cannot listen on {host}:{port} ({exc.strerror})") from None
    return sock


def serve(host="127.0.0.1", port=8000, *, open_browser=False, workers=2, time_limit=10.0,
          stream=sys.stderr):
    """Serve the page and the API until interrupted.

    Parameters
    ----------
    host : str
        Interface to listen on; anything but loopback prints a warning.
    port : int
        TCP port (0: any free port; the URL printed names it).
    open_browser : bool
        Open the page in the default browser once listening.
    workers : int
        Solver processes.
    time_limit : float
        Seconds one solve may take (s).
    stream : file
        Where the URL line and warnings go.
    """
    import uvicorn

    sock = _listen(host, port)
    port = sock.getsockname()[1]
    local = is_local(host)
    if not local:
        print(f"rodopt serve: warning: listening on {host}, so other machines can reach the "
              f"page and run solves on this one; use --host 127.0.0.1 to stay local",
              file=stream, flush=True)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/"
    hosts = list(LOCAL_HOSTS) + ([] if local else ["*"])
    app = create_app(workers=workers, time_limit=time_limit, allowed_hosts=hosts)
    print(f"rodopt serve: {url} (Ctrl-C stops)", file=stream, flush=True)
    if open_browser:
        threading.Timer(0.5, webbrowser.open, args=(url,)).start()
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="on",
                            timeout_graceful_shutdown=2)
    try:
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        sock.close()
