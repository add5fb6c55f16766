"""Solver processes with a time limit, so that no solve can block the server.

Each :class:`Worker` is a process (started with ``spawn``) that keeps its own
compiled solvers warm and answers one request body at a time over a pipe.
The server's event loop waits on the pipe without blocking; a solve that
runs past the time limit is stopped by ending its process, and a fresh one
takes its place in the pool. A solve whose answer nobody wants any more
(superseded by a newer request of the same page) may finish within a short
grace period, so its process stays warm; past it, it is stopped too.
"""

import asyncio
import contextlib
import multiprocessing
import os
import signal
import time

__all__ = ["Worker", "WorkerPool", "Cancelled", "TimeLimit", "WorkerDied", "KINDS"]

#: A small scene solved when a worker starts, so the first real request is warm.
_WARM = {"sketch": {"points": [[0.0, 0.0], [0.05, -0.01], [0.1, -0.03], [0.15, -0.06]]},
         "fit": {"segments": 3}, "material": {"EI": 1e-3, "rhoS": 0.01}}


class TimeLimit(Exception):
    """The solve ran longer than the pool's time limit (its process was ended)."""


class Cancelled(Exception):
    """The answer was no longer wanted (superseded); a running solve's process was ended."""


class WorkerDied(Exception):
    """The solver process ended in the middle of a solve (a crash); it was replaced."""


#: What a request asks a solver process to compute: the route's name -> the body's function.
KINDS = ("solve", "simulate")
#: Thread pools of the numeric libraries, one thread each in a solver process: the pool
#: already runs one process per core, and on a busy 2-core machine OpenBLAS threads made
#: ``rodopt.simulate`` (dense solves of N = 100) four times slower.
_ONE_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _main(conn):
    """The loop of a solver process: ``(kind, body)`` in, ``(status, bytes)`` out, until EOF."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the server's to handle
    from .animate import simulate_body
    from .solve import answer, solve_body

    compute = {"solve": solve_body, "simulate": simulate_body}
    answer(_WARM)
    conn.send(("ready", None))
    while True:
        try:
            kind, data = conn.recv()
        except (EOFError, OSError):
            return
        conn.send(answer(data, compute[kind]))


@contextlib.contextmanager
def _one_thread_env():
    """The environment a spawned process starts with: :data:`_ONE_THREAD` set to 1 (unless set)."""
    saved = {name: os.environ.get(name) for name in _ONE_THREAD}
    for name, value in saved.items():
        if value is None:
            os.environ[name] = "1"
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)


class Worker:
    """One solver process and the parent's end of its pipe."""

    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_main, args=(child,), daemon=True,
                                   name="rodopt-serve-solver")
        with _one_thread_env():
            self.process.start()
        child.close()
        self._ready = False

    async def _receive(self):
        """The next message on the pipe, awaited without blocking the event loop."""
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        fd = self.conn.fileno()

        def readable():
            if not future.done():
                future.set_result(None)

        loop.add_reader(fd, readable)
        try:
            await future
        finally:
            loop.remove_reader(fd)
        try:
            return self.conn.recv()
        except (EOFError, OSError):
            raise WorkerDied("the solver process ended in the middle of the solve") from None

    async def ready(self):
        """Wait until the process has started and solved its warm-up scene."""
        if not self._ready:
            await self._receive()
            self._ready = True

    async def solve(self, data, kind="solve"):
        """``(status, body bytes)`` of ``data`` (cancellation propagates to the caller)."""
        await self.ready()
        self.conn.send((kind, data))
        return await self._receive()

    def stop(self):
        """End the process now (it holds no state worth keeping)."""
        try:
            self.conn.close()
        except OSError:
            pass
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(0.5)
            if self.process.is_alive():
                self.process.kill()
                self.process.join(0.5)


class WorkerPool:
    """``size`` solver processes; :meth:`solve` runs one body on an idle one.

    Parameters
    ----------
    size : int
        Number of processes (solves that can run at once).
    time_limit : float
        Seconds a solve may take; past it the solve is stopped (:class:`TimeLimit`).
    grace : float
        Seconds a superseded solve may go on (its answer unused) before its process is
        stopped: a solve that ends soon keeps its warm process; a long one does not hold
        it (the newer request runs on another process meanwhile).
    """

    def __init__(self, size=2, time_limit=10.0, grace=0.5):
        self.size = int(size)
        self.time_limit = float(time_limit)
        self.grace = min(float(grace), self.time_limit)
        self._draining = set()
        self._ctx = multiprocessing.get_context("spawn")
        self._idle = None
        self._all = set()
        self.restarts = 0

    def start(self):
        """Start the processes (call from the event loop that will use the pool)."""
        self._idle = asyncio.Queue()
        for _ in range(self.size):
            self._add()

    def _add(self):
        worker = Worker(self._ctx)
        self._all.add(worker)
        self._idle.put_nowait(worker)

    def _replace(self, worker):
        worker.stop()
        self._all.discard(worker)
        self.restarts += 1
        self._add()

    async def solve(self, data, cancel=None, kind="solve"):
        """Solve ``data`` on an idle process.

        Parameters
        ----------
        data : dict
            The parsed request body.
        cancel : asyncio.Event, optional
            Set by the server when the answer is no longer wanted: waiting for
            a process stops, a running solve is stopped (its process replaced).
        kind : {"solve", "simulate"}
            What to compute (:data:`KINDS`): ``result.json``, or the motion of
            ``POST /api/simulate``.

        Returns
        -------
        status : int
        body : bytes
        seconds : float
            Time from getting a process to the answer.

        Raises
        ------
        TimeLimit, Cancelled, WorkerDied
        """
        if kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
        worker = await _take(self._idle, cancel)
        if worker is None:
            raise Cancelled("superseded while waiting for a solver")
        try:        # a fresh process starts outside the time limit
            started = await _first(worker.ready(), cancel)
        except WorkerDied:
            self._replace(worker)
            raise
        except BaseException:
            self._idle.put_nowait(worker)
            raise
        if not started:
            self._idle.put_nowait(worker)
            raise Cancelled("superseded while a solver was starting")
        t0 = time.perf_counter()
        task = asyncio.ensure_future(worker.solve(data, kind))
        waiters = {task} | ({asyncio.ensure_future(cancel.wait())} if cancel is not None else set())
        try:
            done, _ = await asyncio.wait(waiters, timeout=self.time_limit,
                                         return_when=asyncio.FIRST_COMPLETED)
        except BaseException:
            for w in waiters:
                w.cancel()
            self._replace(worker)
            raise
        for w in waiters - {task}:
            w.cancel()
        if task in done:
            try:
                status, body = task.result()
            except WorkerDied:
                self._replace(worker)
                raise
            self._idle.put_nowait(worker)
            return status, body, time.perf_counter() - t0
        if done:        # superseded: the answer goes unused; a solve about to end keeps its process
            self._draining.add(asyncio.ensure_future(self._drain(worker, task)))
            raise Cancelled("superseded while solving")
        task.cancel()
        self._replace(worker)
        raise TimeLimit(f"the solve took longer than the time limit of {self.time_limit:g} s")

    async def _drain(self, worker, task):
        """Let a superseded solve finish within :attr:`grace` (the process stays warm), else stop it."""
        try:
            await asyncio.wait_for(task, self.grace)
        except (asyncio.TimeoutError, WorkerDied):
            self._replace(worker)
        else:
            self._idle.put_nowait(worker)
        finally:
            self._draining.discard(asyncio.current_task())

    def close(self):
        """Stop every process."""
        for task in list(self._draining):
            task.cancel()
        for worker in list(self._all):
            worker.stop()
        self._all.clear()


async def _take(queue, cancel):
    """The next item of ``queue``, or None if ``cancel`` is set first (nothing is lost)."""
    task = asyncio.ensure_future(queue.get())
    stop = asyncio.ensure_future(cancel.wait()) if cancel is not None else None
    try:
        await asyncio.wait({task} | ({stop} if stop else set()),
                           return_when=asyncio.FIRST_COMPLETED)
    except BaseException:
        if task.done() and not task.cancelled():
            queue.put_nowait(task.result())
        task.cancel()
        raise
    finally:
        if stop is not None:
            stop.cancel()
    if not task.done():
        task.cancel()       # a cancelled Queue.get takes no item
        return None
    if cancel is not None and cancel.is_set():
        queue.put_nowait(task.result())     # taken as the cancel came: give it back
        return None
    return task.result()


async def _first(awaitable, cancel):
    """True once ``awaitable`` is done, False if ``cancel`` is set first (it is then cancelled)."""
    task = asyncio.ensure_future(awaitable)
    if cancel is None:
        await task
        return True
    stop = asyncio.ensure_future(cancel.wait())
    try:
        await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
    except BaseException:
        task.cancel()
        raise
    finally:
        stop.cancel()
    if task.done():
        task.result()
        return True
    task.cancel()
    return False
