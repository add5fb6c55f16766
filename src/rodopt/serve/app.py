"""The web application: the page, ``POST /api/solve`` and its limits.

Routes::

    GET  /             the drawing page (static/index.html; app.js, style.css beside it)
    GET  /api/info     version, limits, whether "play" (dynamics) is available
    POST /api/solve    scene tables as JSON -> result.json (docs/serve.md)
    POST /api/simulate the same plus an ``animate`` table -> the frames of a pull and
                       release from the equilibrium (rodopt.serve.animate)

Statuses of ``/api/solve`` (and of ``/api/simulate``, which shares the rules below): 200 the result; 400 bad input (``{"error": one
line naming the field}``); 409 superseded by a newer request of the same page;
413 over a limit; 415 not ``application/json``; 422 a solver did not
converge; 503 past the time limit. Every error body is ``{"error": "..."}``.

Latest request wins: a page sends ``?client=ID&seq=N`` (N increasing). A
request of the same client with a larger N supersedes the older one: the
older is answered 409 at once; if it was being solved, the solve may finish
within half a second (its answer dropped), else its solver process is stopped
and replaced; a request whose N is not larger than the last one
seen is answered 409 without being solved.
"""

import collections
import contextlib
import json
import re
from importlib import resources

from starlette.applications import Starlette
from starlette.exceptions import HTTPException
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from .._version import __version__
from ..errors import RodoptError
from .animate import MAX_ANIMATE_ARCS, MAX_DURATION, MAX_FPS, check_simulate_body
from .solve import MAX_ARCS, MAX_BODY, MAX_POINTS, RequestError, check_body, error_body, status_of
from .workers import Cancelled, TimeLimit, WorkerDied, WorkerPool

__all__ = ["create_app", "LOCAL_HOSTS", "play_available", "PLAY_REASON"]

#: Host names that reach only this machine.
LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")
#: Tooltip of the "play" button when it is disabled (rodopt without ``rodopt.simulate``).
PLAY_REASON = "needs rodopt.simulate (rodopt.dynamics)"
#: Pages remembered for "latest request wins" (least recently seen forgotten first).
MAX_CLIENTS = 1000

_CLIENT = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_STATIC = {"/": ("index.html", "text/html; charset=utf-8"),
           "/app.js": ("app.js", "text/javascript; charset=utf-8"),
           "/style.css": ("style.css", "text/css; charset=utf-8")}
#: The page loads nothing from elsewhere; a dropped picture is a blob: URL.
_HEADERS = {"Content-Security-Policy": "default-src 'self'; img-src 'self' blob: data:; "
                                       "style-src 'self'; script-src 'self'; "
                                       "connect-src 'self'; frame-ancestors 'none'",
            "X-Content-Type-Options": "nosniff", "Cache-Control": "no-store",
            "Referrer-Policy": "no-referrer"}


def play_available():
    """Whether the page can animate a pull and release: ``rodopt.simulate`` exists.

    Without it the page shows the button disabled with :data:`PLAY_REASON` as its tooltip.
    """
    try:
        from .. import simulate
    except ImportError:
        return False
    return callable(simulate)


def _error(status, text, headers=None):
    return Response(error_body(text), status_code=status, media_type="application/json",
                    headers={**_HEADERS, **(headers or {})})


class _Pages:
    """The newest sequence number of each page and the cancel event of its running request."""

    def __init__(self):
        self._seen = collections.OrderedDict()

    def enter(self, client, seq):
        """The cancel event of a new request, or None if it is not newer than the last one."""
        import asyncio

        last = self._seen.get(client)
        if last is not None and seq <= last[0]:
            return None
        if last is not None:
            last[1].set()
        event = asyncio.Event()
        self._seen[client] = (seq, event)
        self._seen.move_to_end(client)
        while len(self._seen) > MAX_CLIENTS:
            self._seen.popitem(last=False)
        return event


def _page_id(request):
    """``(client, seq)`` from the query, or None without one; RequestError naming the field."""
    client = request.query_params.get("client")
    seq = request.query_params.get("seq")
    if client is None and seq is None:
        return None
    if client is None or not _CLIENT.match(client):
        raise RequestError(f"client: expected 1 to 64 letters, digits, '_' or '-', got {client!r}")
    if seq is None or not re.fullmatch(r"\d{1,15}", seq):
        raise RequestError(f"seq: expected a non-negative integer, got {seq!r}")
    return client, int(seq)


async def _read_body(request):
    """The body bytes; TooLarge-style errors as ``(status, text)``."""
    length = request.headers.get("content-length")
    if length is not None:
        if not length.isdigit():
            return None, (400, f"Content-Length: expected an integer, got {length!r}")
        if int(length) > MAX_BODY:
            return None, (413, f"body: at most {MAX_BODY} bytes (1 MiB), got {int(length)}")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > MAX_BODY:
            return None, (413, f"body: at most {MAX_BODY} bytes (1 MiB), got more")
        chunks.append(chunk)
    return b"".join(chunks), None


def _no_constants(name):
    raise RequestError(f"body: expected finite numbers, got {name} (not JSON)")


def _parse(body):
    """The JSON document of ``body``; RequestError naming what is wrong."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RequestError(f"body: expected UTF-8 JSON, got byte {body[exc.start]:#04x} at "
                           f"{exc.start}") from None
    try:
        return json.loads(text, parse_constant=_no_constants)
    except json.JSONDecodeError as exc:
        raise RequestError(f"body: invalid JSON: {exc.msg} at line {exc.lineno} column "
                           f"{exc.colno}") from None
    except RecursionError:
        raise RequestError("body: JSON nested too deeply") from None


def create_app(*, workers=2, time_limit=10.0, allowed_hosts=LOCAL_HOSTS):
    """The Starlette application of ``rodopt serve``.

    Parameters
    ----------
    workers : int
        Solver processes (solves that run at once).
    time_limit : float
        Seconds one solve may take before it is stopped (503).
    allowed_hosts : sequence of str
        Host names the server answers to (``Host`` header; ``"*"`` for any):
        guards a local server against DNS rebinding.

    Returns
    -------
    starlette.applications.Starlette
        ``app.state.pool`` is the :class:`rodopt.serve.workers.WorkerPool`.
    """
    files = resources.files(__package__) / "static"
    static = {path: (files.joinpath(name).read_bytes(), kind)
              for path, (name, kind) in _STATIC.items()}
    pool = WorkerPool(size=workers, time_limit=time_limit)
    pages = _Pages()

    async def page(request):
        body, kind = static[request.url.path]
        return Response(body, media_type=kind, headers=_HEADERS)

    async def info(request):
        return JSONResponse({"rodopt_version": __version__,
                             "limits": {"body_bytes": MAX_BODY, "points": MAX_POINTS,
                                        "arcs": MAX_ARCS, "time_limit": pool.time_limit,
                                        "animate": {"duration": MAX_DURATION, "fps": MAX_FPS,
                                                    "arcs": MAX_ANIMATE_ARCS}},
                             "play": play_available(),
                             "play_reason": None if play_available() else PLAY_REASON},
                            headers=_HEADERS)

    async def solve(request):
        return await _compute(request, "solve", check_body)

    async def simulate(request):
        return await _compute(request, "simulate", check_simulate_body)

    async def _compute(request, what, check):
        """The shared route of ``/api/solve`` and ``/api/simulate``: ``check`` runs before a solver."""
        kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if kind != "application/json":
            return _error(415, f"Content-Type: expected application/json, got {kind or 'none'!r}")
        body, problem = await _read_body(request)
        if problem:
            return _error(*problem)
        try:
            ident = _page_id(request)
            data = _parse(body)
            check(data)
        except RodoptError as exc:
            return _error(status_of(exc), exc)
        cancel = None
        if ident is not None:
            cancel = pages.enter(*ident)
            if cancel is None:
                return _error(409, f"superseded: seq {ident[1]} is not newer than the last "
                                   f"request of client {ident[0]!r}")
        try:
            status, answer, seconds = await pool.solve(data, cancel, kind=what)
        except Cancelled:
            return _error(409, f"superseded: a newer request of client {ident[0]!r} came in")
        except TimeLimit as exc:
            return _error(503, exc)
        except WorkerDied as exc:
            return _error(500, f"{exc}; it was restarted")
        if cancel is not None and cancel.is_set():
            return _error(409, f"superseded: a newer request of client {ident[0]!r} came in")
        return Response(answer, status_code=status, media_type="application/json",
                        headers={**_HEADERS, "Server-Timing": f"solve;dur={seconds * 1e3:.2f}"})

    async def http_error(request, exc):
        return _error(exc.status_code, f"{request.method} {request.url.path}: {exc.detail}")

    @contextlib.asynccontextmanager
    async def lifespan(app):
        pool.start()
        try:
            yield
        finally:
            pool.close()

    routes = [Route(path, page, methods=["GET", "HEAD"]) for path in _STATIC]
    routes += [Route("/api/info", info, methods=["GET"]),
               Route("/api/solve", solve, methods=["POST"]),
               Route("/api/simulate", simulate, methods=["POST"])]
    hosts = list(allowed_hosts)
    app = Starlette(routes=routes, lifespan=lifespan,
                    exception_handlers={HTTPException: http_error},
                    middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=hosts)])
    app.state.pool = pool
    return app
