"""Running a study: cases planned, already-done cases skipped, chunks run serially, on a
process pool or on a Dask cluster, each finished chunk written at once.

Every input problem (the study file, its sources, the number of cases, the
scheduler, the output folder) is found before anything is computed or
written. The values in the table do not depend on where or in which order a
case ran: each case is solved from its inputs alone (solvers cached per
process are rebuilt or reused, never warm-started from another case).
"""

import contextlib
import json
import os
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from .._version import __version__
from ..errors import SolverError, StudyError
from . import table as T
from .case import case_inputs, case_key, reset_stop, run_chunk, stop_between_cases
from .spec import MAX_CASES, expand_grid, grid_size, load_study
from .sources import load_source

__all__ = ["Case", "Study", "StudyResult", "run_study", "MARKER"]

#: The file that marks a folder as a study's output (only such a folder is written into).
MARKER = ".rodopt-study"


@dataclass(frozen=True)
class Case:
    """One case: its position, key, input columns and sketch."""

    index: int
    key: str
    inputs: dict
    points: object
    error: str = ""

    @property
    def shape(self):
        """Cases of one shape share compiled solvers: run them together."""
        i = self.inputs
        bounded = i["rest_lo"] is not None or i["curvature_lo"] is not None
        return (i["segments"] or 0, i["tolerance"] is not None, bounded, i["method"],
                i["stiffness"], i["stability"])

    def task(self):
        return (self.index, self.key, self.inputs, self.points, self.error)


@dataclass(frozen=True)
class StudyResult:
    """What :meth:`Study.run` did.

    Attributes
    ----------
    table : pyarrow.Table
        Every case of the study done so far, one row each, in case order.
    folder : Path
        The output folder (``table.parquet``, ``table.csv``, ``plots/``).
    cases : int
        Cases in the study.
    ran, reused : int
        Cases computed by this run, and found already done.
    counts : dict
        ``status -> number of rows`` of the table.
    wall_time : float
        Seconds.
    skipped_strokes : int
        Strokes the sources left out (too few distinct points).
    """

    table: object
    folder: Path
    cases: int
    ran: int
    reused: int
    counts: dict
    wall_time: float
    skipped_strokes: int = 0

    def to_pandas(self):
        """The table as a pandas DataFrame (needs pandas)."""
        return self.table.to_pandas()


class Study:
    """A study: sketches from its sources times its grid.

    Parameters
    ----------
    spec : StudySpec or path-like
        A validated study, or a study file to load.
    """

    def __init__(self, spec):
        from .spec import StudySpec

        self.spec = spec if isinstance(spec, StudySpec) else load_study(spec)
        self._sketches = None
        self._skipped = 0

    @classmethod
    def load(cls, path):
        """The study of a file (see ``docs/studies.md``)."""
        return cls(load_study(path))

    @property
    def skipped_strokes(self):
        """Strokes the sources left out (fewer than ``min_points`` distinct points)."""
        self.sketches()
        return self._skipped

    @property
    def size(self):
        """Grid points (each sketch is solved at every one)."""
        return grid_size(self.spec)

    def sketches(self):
        """The sketches of every source, in order (list of ``Sketch``)."""
        if self._sketches is None:
            out, skipped = [], 0
            for source in self.spec.sources:
                loaded = load_source(source, self.spec.source)
                out.extend(loaded.sketches)
                skipped += loaded.skipped
            ids = {}
            for s in out:
                if (s.source, s.sketch) in ids:
                    raise StudyError(f"{self.spec.source}: [source]: sketch {s.sketch!r} of "
                                     f"{s.source} appears twice")
                ids[(s.source, s.sketch)] = True
            self._sketches, self._skipped = out, skipped
        return self._sketches

    def cases(self, *, force=False):
        """Every case, sketch-major (all grid points of the first sketch first).

        Raises
        ------
        StudyError
            More than :data:`~rodopt.study.spec.MAX_CASES` cases without ``force``.
        """
        size = self.size
        self._check_count(size, force, "grid points")
        sketches = self.sketches()
        self._check_count(size * len(sketches), force, "cases")
        if not sketches:
            raise StudyError(f"{self.spec.source}: [source]: no sketch (every stroke was left "
                             f"out or the sources are empty)")
        grid = expand_grid(self.spec)
        out = []
        for sketch in sketches:
            for point in grid:
                inputs = case_inputs(sketch, point)
                out.append(Case(len(out), case_key(inputs, sketch.points), inputs,
                                sketch.points, sketch.error))
        return out

    def _check_count(self, count, force, what):
        if count > MAX_CASES and not force:
            raise StudyError(f"{self.spec.source}: [grid]: {count:,} {what}, more than "
                             f"{MAX_CASES:,}; pass --force (force=True) to run them anyway")

    def run(self, out, *, jobs=1, scheduler=None, limit=None, force=False, progress=False,
            plots=True, timeout=10.0):
        """Run the cases not yet in ``out`` and write the table.

        Parameters
        ----------
        out : path-like
            Output folder (created; a folder of another kind is refused).
        jobs : int
            Worker processes on this machine (1: in this process).
        scheduler : str or distributed.Client, optional
            A Dask scheduler address (``tcp://HOST:PORT``) or client; ``jobs`` is then ignored.
        limit : int, optional
            Run only the first ``limit`` cases of the study (the table keeps the others
            already done).
        force : bool
            Allow more than :data:`~rodopt.study.spec.MAX_CASES` cases.
        progress : bool
            A progress bar with an ETA on stderr (tqdm).
        plots : bool
            Draw the study's ``[output]`` pictures into ``out/plots``.
        timeout : float
            Seconds to wait for the scheduler.

        Returns
        -------
        StudyResult
        """
        t0 = time.perf_counter()
        if limit is not None and (isinstance(limit, bool) or not isinstance(limit, int)
                                  or limit < 1):
            raise StudyError(f"--limit: expected a positive integer, got {limit!r}")
        if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
            raise StudyError(f"--jobs: expected a positive integer, got {jobs!r}")
        T._pa()
        # the workers start (importing the solvers) while the cases are planned
        pool = _Pool(jobs) if scheduler is None and jobs > 1 else None
        try:
            cases, chosen, todo, merged = self._run(out, pool, scheduler, limit, force,
                                                    progress, timeout)
        except BaseException:
            if pool is not None:
                pool.kill()
            raise
        if pool is not None:
            pool.close()
        out = Path(out)
        counts = {}
        for status in merged.column("status").to_pylist():
            counts[status] = counts.get(status, 0) + 1
        result = StudyResult(table=merged, folder=out, cases=len(cases), ran=len(todo),
                             reused=len(chosen) - len(todo), counts=counts,
                             wall_time=time.perf_counter() - t0,
                             skipped_strokes=self._skipped)
        _write_summary(out, self.spec, result)
        if plots and (self.spec.plots or self.spec.gallery):
            from .plots import draw_study

            draw_study(self.spec, merged, self.sketches(), out / "plots")
        return result

    def _run(self, out, pool, scheduler, limit, force, progress, timeout):
        cases = self.cases(force=force)
        out = Path(out)
        _check_out(out, self.spec.name)
        client, own = (_connect(scheduler, timeout) if scheduler is not None else (None, False))
        try:
            out.mkdir(parents=True, exist_ok=True)
            with _exclusive(out):
                (out / MARKER).write_text(f"{self.spec.name}\n", encoding="utf-8")
                done = T.done_keys(out)
                chosen = cases if limit is None else cases[:limit]
                todo = [c for c in chosen if c.key not in done]
                merged = self._execute(out, todo, len(chosen), cases, pool, client, progress)
        finally:
            if own:
                client.close()
        return cases, chosen, todo, merged

    def _execute(self, out, todo, chosen, cases, pool, client, progress):
        chunks = _chunks(todo, self.spec.chunk)
        bar = _bar(progress and todo, chosen, chosen - len(todo))
        try:
            def sink(rows):
                T.write_part(out, rows)
                if bar is not None:
                    bar.update(len(rows))

            if client is not None:
                _run_dask(client, chunks, sink)
            elif pool is not None and len(chunks) > 1:
                pool.run(chunks, sink)
            else:
                with _stop_at_case_boundaries():
                    for chunk in chunks:
                        sink(run_chunk(chunk)[0])
        finally:
            if bar is not None:
                bar.close()
            # whatever finished is merged, also on an interruption
            merged = T.consolidate(out, {c.key: c.index for c in cases})
        return merged


@contextlib.contextmanager
def _exclusive(out):
    """One run at a time per output folder (an advisory lock on ``DIR/.lock``)."""
    try:
        import fcntl
    except ImportError:         # pragma: no cover - not POSIX: no lock
        yield
        return
    with open(out / ".lock", "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise StudyError(f"--out: {str(out)!r} is being written by another rodopt study "
                             f"run; wait for it or choose another --out") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def run_study(study, out, **options):
    """Run a study file (or :class:`Study`) into ``out``; options as :meth:`Study.run`."""
    study = study if isinstance(study, Study) else Study(study)
    return study.run(out, **options)


def _check_out(out, name):
    if out.exists() and not out.is_dir():
        raise StudyError(f"--out: expected a folder, got the file {str(out)!r}")
    if out.is_dir() and any(out.iterdir()):
        marker = out / MARKER
        if not marker.is_file():
            raise StudyError(f"--out: {str(out)!r} is not empty and holds no study ({MARKER} "
                             f"missing); remove it or choose another --out")
        other = marker.read_text(encoding="utf-8").strip()
        if other != name:
            raise StudyError(f"--out: {str(out)!r} holds the table of study {other!r}, not "
                             f"{name!r}; choose another --out")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK | os.X_OK):
        raise StudyError(f"--out: cannot write in {str(probe)!r} (permission denied)")


def _chunks(cases, size):
    """Cases grouped by shape (first-seen order, stable inside), cut into chunks."""
    groups = {}
    for case in cases:
        groups.setdefault(case.shape, []).append(case.task())
    out = []
    for tasks in groups.values():
        out.extend(tasks[i:i + size] for i in range(0, len(tasks), size))
    return out


def _bar(progress, total, initial):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="case", mininterval=0.5, smoothing=0.05,
                dynamic_ncols=True)


@contextlib.contextmanager
def _stop_at_case_boundaries():
    """SIGINT and SIGTERM stop the serial run between two cases (see
    :func:`~rodopt.study.case.stop_between_cases`); the old handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    reset_stop()
    old = {s: signal.signal(s, stop_between_cases) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        reset_stop()


def _watch_parent(parent):
    """A pool worker outlives a parent killed by SIGKILL (its queues stay open): exit then."""
    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _init_worker():
    """Pool worker: Ctrl-C is the parent's to handle; it exits when the parent is gone;
    the solver modules loaded once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    from ..fit import arcs  # noqa: F401
    from ..statics import inverse  # noqa: F401


def _result(future):
    """A chunk's rows; a worker that died (killed, out of memory, a crash in compiled
    code) ends the run with one line, the chunks already finished kept."""
    try:
        return future.result()[0]
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - BrokenProcessPool, distributed.KilledWorker
        raise _worker_died(exc) from None


def _worker_died(exc):
    text = " ".join(str(exc).split()) or type(exc).__name__
    return SolverError(f"a worker process died ({type(exc).__name__}: {text[:200]}); the "
                       f"chunks finished are kept, rerun to resume")


def _ready():
    return os.getpid()


class _Pool:
    """A process pool of ``jobs`` workers, started at once; chunks at most 2 per worker
    in flight (memory stays flat)."""

    def __init__(self, jobs):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.jobs = jobs
        self.pool = ProcessPoolExecutor(max_workers=jobs,
                                        mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_init_worker)
        for _ in range(jobs):       # spawns the workers now, not at the first chunk
            self.pool.submit(_ready)

    def run(self, chunks, sink):
        from concurrent.futures.process import BrokenProcessPool

        try:
            self._run(chunks, sink)
        except BrokenProcessPool as exc:     # from submit, once a worker has died
            raise _worker_died(exc) from None

    def _run(self, chunks, sink):
        from concurrent.futures import FIRST_COMPLETED, wait

        pending, queue = set(), iter(chunks)
        for chunk in queue:
            pending.add(self.pool.submit(run_chunk, chunk))
            if len(pending) >= 2 * self.jobs:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                sink(_result(future))
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(self.pool.submit(run_chunk, nxt))

    def kill(self):
        """Stop now (an interruption or an error): workers terminated, then killed."""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(1.0)
            if proc.is_alive():
                proc.kill()

    def close(self):
        self.pool.shutdown(wait=True)


def _connect(scheduler, timeout):
    """(client, owned): a Dask client for an address, or the client given."""
    if not isinstance(scheduler, str):
        return scheduler, False
    try:
        from distributed import Client
    except ImportError:
        raise StudyError("--scheduler needs dask distributed: pip install 'rodopt[study]'") \
            from None
    if not scheduler.strip():
        raise StudyError("--scheduler: expected an address like tcp://HOST:PORT, got ''")
    try:
        client = Client(scheduler, timeout=f"{float(timeout)}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, ValueError of the URL
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise StudyError(f"--scheduler: cannot reach {scheduler!r} within {timeout:g} s "
                         f"({text[:200]})") from None
    return client, True


def _run_dask(client, chunks, sink):
    """Chunks as Dask tasks, at most 2 per worker in flight."""
    from distributed import as_completed

    workers = max(1, len(client.scheduler_info().get("workers", {})))
    queue = iter(chunks)
    live = {client.submit(run_chunk, c, pure=False) for _, c in zip(range(2 * workers), queue)}
    if not live:
        return
    flow = as_completed(list(live), loop=client.loop)
    try:
        for future in flow:
            live.discard(future)
            sink(_result(future))
            nxt = next(queue, None)
            if nxt is not None:
                nxt = client.submit(run_chunk, nxt, pure=False)
                live.add(nxt)
                flow.add(nxt)
    except BaseException:
        client.cancel(list(live))
        raise


def _write_summary(out, spec, result):
    data = {"study": spec.name, "description": spec.description, "file": spec.source,
            "rodopt_version": __version__, "cases": result.cases, "rows": result.table.num_rows,
            "ran": result.ran, "reused": result.reused, "counts": result.counts,
            "skipped_strokes": result.skipped_strokes, "wall_time": result.wall_time}
    tmp = out / ".study.json.tmp"
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, out / "study.json")
