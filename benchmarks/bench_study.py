"""Benchmark of ``rodopt study``: Hershey strokes times stiffnesses, at scale.

Measures, on one study of every Hershey stroke (32 fonts, strokes of >= 3
distinct points) times two stiffnesses (about 17,500 cases):

* throughput (cases/s) with 1 and 2 worker processes, and the speed-up;
* per-case overhead: everything but the solve, as a fraction of the time
  the workers were busy or should have been (``1 - sum(fit + statics) /
  (wall * workers)``), and inside a case alone (``time_case - fit - statics``);
* memory: resident set size of the run (parent and workers) sampled every
  0.2 s, at each quarter of the run and its peak;
* the same study on a 2-worker Dask LocalCluster: the table equals the
  serial one (values, row order aside, timings left out);
* killed (SIGKILL) at about half, then run again: the cases already done are
  not redone and the final table equals the uninterrupted one.

Run from the repository root (adds the run to benchmarks/results_study.json)::

    python benchmarks/bench_study.py            # the whole study, about 5 minutes
    python benchmarks/bench_study.py --quick    # 3 fonts, to try the script
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import psutil
import pyarrow.parquet as pq

import rodopt
from rodopt.study import table as T
from rodopt.study.case import TIMING_COLUMNS

ROOT = Path(__file__).resolve().parents[1]

STUDY = """
name = "bench-study"
description = "Hershey strokes x 2 stiffnesses (benchmark)"
[[source]]
hershey = {fonts}
scale = 0.005
[grid]
EI = [1e-5, 1e-4]
rhoS = 0.01
segments = 8
corners = "round"
[run]
chunk = 64
"""


class Memory:
    """RSS of this process and its children, sampled in a thread; also the CPU time the
    children used (last sample of each), to tell a slow run from a busy machine."""

    def __init__(self, period=0.2):
        self.period, self.samples, self._stop = period, [], threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.child_cpu = {}

    def _rss(self):
        me = psutil.Process()
        total = me.memory_info().rss
        for child in me.children(recursive=True):
            try:
                total += child.memory_info().rss
                t = child.cpu_times()
                self.child_cpu[child.pid] = t.user + t.system
            except psutil.Error:
                pass
        return total

    def _run(self):
        t0 = time.perf_counter()
        while not self._stop.is_set():
            self.samples.append((time.perf_counter() - t0, self._rss()))
            self._stop.wait(self.period)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def summary(self):
        if not self.samples:
            return {}
        end = self.samples[-1][0]
        quarters = {}
        for q in (0.25, 0.5, 0.75, 1.0):
            near = min(self.samples, key=lambda s: abs(s[0] - q * end))
            quarters[f"{int(q * 100)}%"] = round(near[1] / 2**20, 1)
        return {"peak_MiB": round(max(s[1] for s in self.samples) / 2**20, 1),
                "at_MiB": quarters}


def values(table):
    rows = table.drop_columns(list(TIMING_COLUMNS)).to_pylist()
    return {r["key"]: r for r in rows}


def timed_run(path, out, jobs=1, scheduler=None):
    cpu0 = time.process_time()
    with Memory() as mem:
        t0 = time.perf_counter()
        result = rodopt.study.run_study(path, out, jobs=jobs, scheduler=scheduler, plots=False)
        wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0 + sum(mem.child_cpu.values())
    table = result.table
    fit = sum(table.column("time_fit").to_pylist()[i] or 0.0 for i in range(table.num_rows))
    statics = sum(v or 0.0 for v in table.column("time_statics").to_pylist())
    case = sum(table.column("time_case").to_pylist())
    workers = jobs if scheduler is None else 2
    return {
        "cases": table.num_rows, "wall_s": round(wall, 2),
        "cases_per_s": round(table.num_rows / wall, 1),
        "solve_s": round(fit + statics, 2),
        "overhead_fraction": round(1.0 - (fit + statics) / (wall * workers), 4),
        "in_case_overhead_fraction": round(1.0 - (fit + statics) / case, 4),
        "memory": mem.summary(), "counts": result.counts,
        # CPU seconds of the run (this process and its workers, sampled) per wall second:
        # 1 worker alone on a core is ~1, 2 workers with two free cores ~2
        "cpu_s": round(cpu, 1), "cores_used": round(cpu / wall, 2),
    }, table


def kill_and_resume(path, out, reference):
    cmd = [sys.executable, "-m", "rodopt", "study", str(path), "--out", str(out), "--quiet",
           "--no-plots", "--jobs", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    half = len(reference) // 2
    while True:
        parts = list((out / "parts").glob("part-*.parquet")) if (out / "parts").is_dir() else []
        if len(parts) * 64 >= half or proc.poll() is not None:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # the pool's workers die with their parent's pipes; wait until they are gone
    time.sleep(1.0)
    done = len(T.done_keys(out))
    t0 = time.perf_counter()
    again = rodopt.study.run_study(path, out, jobs=2, plots=False)
    return {"done_before_kill": done, "rerun_ran": again.ran, "rerun_reused": again.reused,
            "rerun_wall_s": round(time.perf_counter() - t0, 2),
            "equal_to_uninterrupted": values(again.table) == reference}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 fonts only")
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--skip-kill", action="store_true")
    parser.add_argument("--note", default="", help="stored with the run (e.g. the load)")
    parser.add_argument("--json", default=str(ROOT / "benchmarks" / "results_study.json"))
    args = parser.parse_args()
    fonts = '["futural", "timesr", "scriptc"]' if args.quick else '"*"'
    report = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "machine": f"{os.cpu_count()} cores", "load_before": os.getloadavg(),
              "rodopt": rodopt.__version__, "note": args.note}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        path = tmp / "study.toml"
        path.write_text(STUDY.format(fonts=fonts))
        serial, table = timed_run(path, tmp / "serial", jobs=1)
        report["serial"] = serial
        print("1 worker:", json.dumps(serial), flush=True)
        reference = values(table)
        pooled, table2 = timed_run(path, tmp / "pool", jobs=2)
        pooled["equal_to_serial"] = values(table2) == reference
        report["pool_2"] = pooled
        report["speedup"] = round(pooled["cases_per_s"] / serial["cases_per_s"], 2)
        print("2 workers:", json.dumps(pooled), "speed-up", report["speedup"], flush=True)
        if not args.skip_dask:
            import dask as dask_config
            from distributed import LocalCluster

            # Dask's statistical profiler samples every worker thread each 10 ms: with
            # cases of a few ms of Python it makes them about 1.5 times slower
            with dask_config.config.set({"distributed.worker.profile.enabled": False}), \
                    LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 dashboard_address=":0") as cluster:
                dask, table3 = timed_run(path, tmp / "dask", scheduler=cluster.scheduler_address)
            dask["equal_to_serial"] = values(table3) == reference
            report["dask_2"] = dask
            print("dask 2 workers:", json.dumps(dask), flush=True)
        if not args.skip_kill:
            report["kill_resume"] = kill_and_resume(path, tmp / "killed", reference)
            print("kill and resume:", json.dumps(report["kill_resume"]), flush=True)
    report["load_after"] = os.getloadavg()
    # every run is kept: on a shared machine one run alone says little
    path = Path(args.json)
    runs = json.loads(path.read_text()) if path.is_file() else []
    runs.append(report)
    path.write_text(json.dumps(runs, indent=1) + "\n")
    print(f"added to {args.json}")


if __name__ == "__main__":
    main()
