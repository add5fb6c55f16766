"""The ``rodopt`` command.

::

    rodopt solve SCENE... --out DIR [--quiet] [--jobs N] [--no-plots]
    rodopt study STUDY.toml --out DIR [--jobs N] [--scheduler ADDRESS] [--limit N] [--force]
    rodopt serve [--host 127.0.0.1] [--port 8000] [--open] [--workers N] [--time-limit S]

Exit status: 0 success; 2 bad input (a scene, its files, infeasible bounds:
one line ``rodopt: error: FILE: [table].field: ...`` on stderr, no
traceback); 3 a solver did not converge. Outputs of a scene are written to
a temporary folder inside DIR and renamed into place only when complete.

A ``bench`` subcommand is registered when a ``rodopt.bench`` module exists
and provides ``register(subparsers)``.
"""

import argparse
import importlib.util
import os
import sys
import time

from .errors import RodoptError, SolverError

__all__ = ["main", "build_parser"]

EXIT_INPUT = 2
EXIT_SOLVER = 3


def _exit_code(exc):
    return EXIT_SOLVER if isinstance(exc, SolverError) else EXIT_INPUT


def _one_line(exc):
    return " ".join(str(exc).split())


def _jobs(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse with the command's one-line error format (usage stays in --help)."""

    def error(self, message):
        self.exit(EXIT_INPUT, f"rodopt: error: {self.prog}: {message} (see '{self.prog} --help')\n")


def build_parser():
    from ._version import __version__

    parser = _Parser(
        prog="rodopt",
        description="Stable inverse dynamic curves: turn a sketched planar curve into an elastic "
                    "rod that hangs in stable equilibrium under gravity in exactly that shape.",
        epilog="Scene files are documented in docs/scenes.md; run 'rodopt solve --help' for the "
               "options of solve.")
    parser.add_argument("--version", action="version", version=f"rodopt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    solve = sub.add_parser(
        "solve", help="solve scene files and write results and pictures",
        description="Solve each scene (fit arcs to the sketch, inverse statics, stability, "
                    "optional forward-statics check) and write DIR/<name>/result.json and the "
                    "pictures the scene asks for (overview, curvature, stability).",
        epilog="Exit status: 0 ok, 2 bad scene or input (one line on stderr naming file, field "
               "and problem), 3 solver failure. Nothing half-written is left in DIR.")
    solve.add_argument("scenes", nargs="+", metavar="SCENE", help="scene files (TOML)")
    solve.add_argument("--out", "-o", required=True, metavar="DIR",
                       help="output folder; each scene writes DIR/<name>/ (replaced if present)")
    solve.add_argument("--quiet", "-q", action="store_true",
                       help="no progress lines and no summary table (errors still go to stderr)")
    solve.add_argument("--jobs", "-j", type=_jobs, default=1, metavar="N",
                       help="solve up to N scenes in parallel processes (default 1: one process, "
                            "which reuses solvers across scenes of the same shape)")
    solve.add_argument("--no-plots", action="store_true",
                       help="write result.json only, no pictures")
    solve.set_defaults(func=_cmd_solve)
    _add_study(sub)
    _add_serve(sub)
    if importlib.util.find_spec("rodopt.bench") is not None:
        from .bench import harness as bench

        if hasattr(bench, "register"):
            bench.register(sub)
    return parser


# ---------------------------------------------------------------------------
# solve


def _progress_printer(stream):
    def progress(name, stage, seconds, text):
        extra = f": {text}" if text else ""
        print(f"[{name}] {stage} {seconds:.3f} s{extra}", file=stream, flush=True)
    return progress


def _solve_one(source, out, plots, quiet):
    """Worker: solve and write one scene. Returns (summary or None, error line, code)."""
    from .io.pipeline import run_scene

    progress = None if quiet else _progress_printer(sys.stderr)
    try:
        result = run_scene(source, out, plots=plots, progress=progress)
    except RodoptError as exc:
        return None, _one_line(exc), _exit_code(exc)
    return _summary_row(result), None, 0


def _worker_signals():
    """In a worker: Ctrl-C is the parent's to handle; SIGTERM unwinds (cleaning up)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _solve_parallel(scenes, args, plots):
    """Scenes on a process pool; on Ctrl-C or SIGTERM the workers are stopped within a second.

    Workers ignore SIGINT; the parent sends them SIGTERM, which unwinds each one
    through its clean-up (no temporary folder is left), then kills what remains.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=min(args.jobs, len(scenes)), mp_context=ctx,
                               initializer=_worker_signals)
    try:
        futures = [pool.submit(_solve_one, s.source, args.out, plots, args.quiet) for s in scenes]
        outcomes = [f.result() for f in futures]
    except BaseException:
        workers = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers:
            proc.terminate()
        deadline = time.monotonic() + 1.0
        for proc in workers:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        # a worker killed inside C code had no chance to clean up: its temporary folder goes
        from .io.pipeline import remove_stale

        for scene in scenes:
            remove_stale(args.out, scene.name)
        raise
    pool.shutdown(wait=True)
    return outcomes


def _summary_row(result):
    return {
        "scene": result["scene"],
        "N": result["fit"]["segments"],
        # the rms distance from the sketch to the spline (not the node-to-gate rms)
        "fit_rms": result["fit"]["rms_distance"],
        "stable": result["stable"],
        "EI": result["material"]["EI"],
        "EI_c": result["critical_stiffness"],
        "residual": result["residual"],
        "verify": (result["verify"] or {}).get("max_error"),
        "verified": (result["verify"] or {}).get("verified"),
        "time": result["timings"]["total"],
        "folder": result["folder"],
    }


def _g(value):
    return "-" if value is None else f"{value:.3g}"


def _table(rows):
    head = ("scene", "N", "fit rms (m)", "stable", "EI (N m^2)", "EI_c (N m^2)", "residual",
            "verify (m)", "time (s)")
    body = [(r["scene"], str(r["N"]), _g(r["fit_rms"]),
             "-" if r["stable"] is None else ("yes" if r["stable"] else "NO"),
             _g(r["EI"]), _g(r["EI_c"]), _g(r["residual"]),
             ("failed" if r.get("verified") is False and r["verify"] is None else
              _g(r["verify"]) + (" (> tol)" if r.get("verified") is False else "")),
             f"{r['time']:.2f}")
            for r in rows]
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in [head] + body]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _check_out(out):
    """Why ``out`` cannot be the output folder (a file, or under a file), or None."""
    if not str(out).strip():
        return "expected a folder name, got an empty string"
    path = os.path.abspath(out)
    while not os.path.exists(path):
        parent = os.path.dirname(path)
        if parent == path:
            return None
        path = parent
    if not os.path.isdir(path):
        where = "" if path == os.path.abspath(out) else f" (inside {path})"
        return f"expected a folder, got the file {out!r}{where}"
    return None


def _cmd_solve(args):
    from .io.scene import load_scene

    out_error = _check_out(args.out)
    if out_error:
        print(f"rodopt: error: --out: {out_error}", file=sys.stderr)
        return EXIT_INPUT
    # validate every scene before solving any: a typo costs no compute
    scenes, failed = [], False
    for path in args.scenes:
        try:
            scenes.append(load_scene(path))
        except RodoptError as exc:
            print(f"rodopt: error: {_one_line(exc)}", file=sys.stderr)
            failed = True
    if failed:
        return EXIT_INPUT
    names = {}
    for scene in scenes:
        if scene.name in names:
            print(f"rodopt: error: {scene.source}: name: {scene.name!r} is also the name of "
                  f"{names[scene.name]}; both would write {os.path.join(args.out, scene.name)}",
                  file=sys.stderr)
            return EXIT_INPUT
        names[scene.name] = scene.source

    # every output folder checked before any scene is solved: nothing is replaced that
    # rodopt did not write, and a folder that cannot be written costs no compute
    from .io.pipeline import check_target

    for scene in scenes:
        problem = check_target(args.out, scene.name)
        if problem:
            print(f"rodopt: error: --out: {problem}", file=sys.stderr)
            return EXIT_INPUT
    plots = not args.no_plots
    t0 = time.perf_counter()
    if args.jobs > 1 and len(scenes) > 1:
        outcomes = _solve_parallel(scenes, args, plots)
    else:
        outcomes = [_solve_one(scene, args.out, plots, args.quiet) for scene in scenes]

    code, rows = 0, []
    for row, error, status in outcomes:
        if error is not None:
            print(f"rodopt: error: {error}", file=sys.stderr)
            code = max(code, status)
        else:
            rows.append(row)
    if not args.quiet and rows:
        if len(scenes) > 1:
            print(_table(rows))
            print(f"{len(rows)} of {len(scenes)} scenes solved in "
                  f"{time.perf_counter() - t0:.2f} s; results in {args.out}")
        else:
            print(f"{rows[0]['scene']}: {'-' if rows[0]['stable'] is None else ('stable' if rows[0]['stable'] else 'UNSTABLE')}"
                  f", EI_c {_g(rows[0]['EI_c'])} N m^2, residual {_g(rows[0]['residual'])}, "
                  f"fit rms {_g(rows[0]['fit_rms'])} m -> {rows[0]['folder']}")
    return code


# ---------------------------------------------------------------------------
# study


def _add_study(sub):
    study = sub.add_parser(
        "study", help="run a study: sketches times a parameter grid, one table",
        description="Solve every sketch of the study's sources at every point of its grid and "
                    "write DIR/table.parquet and DIR/table.csv (one row per case: inputs, "
                    "outputs, timings, status, error), DIR/study.json and the pictures of its "
                    "[output] table. A rerun skips the cases already in the table.",
        epilog="Study files are documented in docs/studies.md. Exit status: 0 done (failed "
               "cases are rows with their error), 2 bad study, source, grid, scheduler or "
               "--out (one line on stderr, nothing written), 3 a worker process died, 130 "
               "interrupted (3 and 130: finished chunks kept; rerun to resume).")
    study.add_argument("study", metavar="STUDY", help="study file (TOML)")
    study.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder")
    study.add_argument("--jobs", "-j", type=_jobs, default=1, metavar="N",
                       help="worker processes on this machine (default 1)")
    study.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on a Dask distributed cluster, e.g. tcp://HOST:8786 "
                            "(--jobs is then ignored)")
    study.add_argument("--timeout", type=_seconds, default=10.0, metavar="S",
                       help="seconds to wait for the scheduler (default 10)")
    study.add_argument("--limit", type=_jobs, metavar="N",
                       help="run only the first N cases (try a study before the whole)")
    study.add_argument("--force", action="store_true",
                       help="allow studies of more than 1,000,000 cases")
    study.add_argument("--no-plots", action="store_true", help="write the table only")
    study.add_argument("--quiet", "-q", action="store_true",
                       help="no progress bar and no summary line")
    study.set_defaults(func=_cmd_study)


def _cmd_study(args):
    from .study import Study

    if not str(args.out).strip():
        print("rodopt: error: --out: expected a folder name, got an empty string",
              file=sys.stderr)
        return EXIT_INPUT
    study = Study.load(args.study)
    result = study.run(args.out, jobs=args.jobs, scheduler=args.scheduler, limit=args.limit,
                       force=args.force, progress=not args.quiet, plots=not args.no_plots,
                       timeout=args.timeout)
    if not args.quiet:
        counts = ", ".join(f"{n} {s}" for s, n in sorted(result.counts.items()))
        print(f"{study.spec.name}: {result.table.num_rows} of {result.cases} cases in the table "
              f"({counts}); {result.ran} run now, {result.reused} already done, in "
              f"{result.wall_time:.1f} s -> {os.path.join(args.out, 'table.parquet')}")
    return 0


# ---------------------------------------------------------------------------
# serve


def _port(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer 0..65535, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected an integer 0..65535, got {value}")
    return value


def _seconds(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _add_serve(sub):
    serve = sub.add_parser(
        "serve", help="the drawing page: draw a stroke in the browser and watch the rod hang",
        description="A local web server with the drawing page (GET /) and its solve API "
                    "(POST /api/solve: the tables of a scene as JSON, the JSON of result.json "
                    "back). Needs the serve extra: pip install 'rodopt[serve]'.",
        epilog="docs/serve.md documents the page and the API. Listening on anything but "
               "127.0.0.1 or localhost prints a warning: other machines could run solves.")
    serve.add_argument("--host", default="127.0.0.1",
                       help="interface to listen on (default 127.0.0.1: this machine only)")
    serve.add_argument("--port", type=_port, default=8000,
                       help="TCP port (default 8000; 0 picks a free one)")
    serve.add_argument("--open", action="store_true", help="open the page in the web browser")
    serve.add_argument("--workers", type=_jobs, default=2, metavar="N",
                       help="solver processes, solves that can run at once (default 2)")
    serve.add_argument("--time-limit", type=_seconds, default=10.0, metavar="S",
                       help="seconds one solve may take before it is stopped (default 10)")
    serve.set_defaults(func=_cmd_serve)


def _cmd_serve(args):
    if importlib.util.find_spec("starlette") is None or importlib.util.find_spec("uvicorn") is None:
        print("rodopt: error: serve: needs Starlette and uvicorn: pip install 'rodopt[serve]'",
              file=sys.stderr)
        return EXIT_INPUT
    from .serve.server import serve

    serve(args.host, args.port, open_browser=args.open, workers=args.workers,
          time_limit=args.time_limit)
    return 0


def main(argv=None):
    """Entry point of the ``rodopt`` command; returns the exit status."""
    import signal

    parser = build_parser()
    args = parser.parse_args(argv)
    if argv is None:        # the command itself: SIGTERM unwinds like Ctrl-C (cleaning up)
        signal.signal(signal.SIGTERM, _raise_interrupt)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return EXIT_INPUT
    try:
        return args.func(args)
    except RodoptError as exc:
        print(f"rodopt: error: {_one_line(exc)}", file=sys.stderr)
        return _exit_code(exc)
    except KeyboardInterrupt:
        print("rodopt: interrupted", file=sys.stderr)
        return 130
