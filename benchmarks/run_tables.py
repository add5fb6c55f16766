"""Markdown tables of a ``rodopt bench`` output folder (for benchmarks/README.md).

Run: python3 benchmarks/run_tables.py bench-out [--copy-images benchmarks/img]

``--copy-images`` redraws the plots from the CSVs at 72 dpi into that folder.
"""

import argparse
import csv
import json
from pathlib import Path

from rodopt.bench.harness import _plots, slopes

ORDER = ("fit", "inverse", "bounded", "forward", "critical", "ipopt", "stress")


def read(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            if k in ("method", "reference"):
                continue
            try:
                r[k] = int(v) if k in ("N", "failed", "wrong", "solves", "iterations") else float(v)
            except (TypeError, ValueError):
                pass
    return rows


def fmt(v):
    if isinstance(v, float):
        return f"{v:.3g}"
    return "" if v is None else str(v)


def table(rows, keys):
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    out += ["| " + " | ".join(fmt(r.get(k)) for k in keys) + " |" for r in rows]
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("--copy-images", metavar="DIR")
    args = ap.parse_args(argv)
    folder = Path(args.folder)
    targets = json.loads((folder / "targets.json").read_text())
    print("machine:", json.dumps(targets["machine"]))
    for name in ORDER:
        path = folder / f"{name}.csv"
        if not path.exists():
            continue
        rows = read(path)
        errors = [k for k in rows[0] if k.startswith("error_")]
        keys = ["method", "N", "time_s", "build_s"] + errors
        if name == "stress":
            keys = ["method", "N", "time_s", "error_worst", "failed", "wrong", "solves", "reference"]
        elif "iterations" in rows[0]:
            keys.append("iterations")
        if "failed" in rows[0] and name != "stress":
            keys.append("failed")
        print(f"\n### {name}\n")
        print(table(rows, keys))
        if name not in ("stress", "ipopt"):
            print("\nslopes of log time against log N (3 largest N >= 100):",
                  ", ".join(f"{m} {s:.2f}" for m, s in slopes([r for r in rows if not r.get("failed")]).items()))
    print("\n### targets\n")
    print(json.dumps(targets["targets"], indent=1))
    if args.copy_images:          # redrawn from the CSVs at a smaller resolution
        dest = Path(args.copy_images)
        dest.mkdir(parents=True, exist_ok=True)
        for name in ORDER[:-1]:
            path = folder / f"{name}.csv"
            if path.exists():
                _plots(name, read(path), dest, dpi=72)


if __name__ == "__main__":
    main()
