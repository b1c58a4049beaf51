#!/usr/bin/env python3
"""The windowed training-curve figures of BENCHMARKS.md's compact-vs-crowdnav tables.

For each source, a `metrics.tsv` of a local `relnav run nav.train --out DIR` (columns
step, name, value after a header) or a coordinator's run (`run:ID` with `--server`),
prints return / SR / CR / TR (%) at each mark: the mean of the logged last-100-episode
figures (`train_return`, `train_sr_pct`, `train_cr_pct`, `train_tr_pct`) over the
`--window` env steps before the mark. With `--average`, a last line gives the mean over
the sources and their sample standard deviation (n - 1).

    python3 experiments/scripts/nav_curve_windows.py runs/cv-*/metrics.tsv --marks 100000,200000,300000,400000,500000
    python3 experiments/scripts/nav_curve_windows.py run:1 run:2 run:3 --server http://127.0.0.1:8080 \\
        --marks 2000000 --window 200000 --average
"""

import argparse
import collections
import json
import math
import statistics
import urllib.request

NAMES = ["train_return", "train_sr_pct", "train_cr_pct", "train_tr_pct"]


def read_tsv(path):
    points = collections.defaultdict(dict)
    with open(path) as tsv:
        next(tsv)
        for line in tsv:
            step, name, value = line.rstrip("\n").split("\t")[:3]
            points[name][float(step)] = float(value)  # a step logged twice (a resumed run) keeps the later value
    return points


def read_run(server, run_id):
    rows, after = [], 0
    while True:  # a page at a time, following the cursor while the reply says more
        url = f"{server.rstrip('/')}/v1/runs/{run_id}/metrics?after={after}&limit=100000"
        with urllib.request.urlopen(url) as reply:
            page = json.load(reply)
        rows.extend(page["points"])
        if not page["more"]:
            break
        after = page["cursor"]
    points = collections.defaultdict(dict)
    for row in sorted(rows, key=lambda row: row["attempt"]):  # the latest attempt's value wins
        points[row["name"]][float(row["step"])] = float(row["value"])
    return points


def window_mean(points, mark, window):
    values = [value for step, value in points.items() if mark - window < step <= mark]
    return sum(values) / len(values) if values else math.nan


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sources", nargs="+", help="metrics.tsv files, or run:ID for a coordinator's run")
    parser.add_argument("--server", default="http://127.0.0.1:8080", help="the coordinator's REST URL, for run:ID")
    parser.add_argument("--marks", default="100000,200000,300000,400000,500000", help="env step marks, comma-separated")
    parser.add_argument("--window", type=float, default=100_000, help="env steps averaged before each mark")
    parser.add_argument("--average", action="store_true", help="also print the mean and sample std over the sources")
    args = parser.parse_args()
    marks = [float(mark) for mark in args.marks.split(",")]
    table = []
    for source in args.sources:
        points = read_run(args.server, source[4:]) if source.startswith("run:") else read_tsv(source)
        row = [[window_mean(points[name], mark, args.window) for name in NAMES] for mark in marks]
        table.append(row)
        print(source, "|", " | ".join(" / ".join(f"{value:.1f}" for value in cell) for cell in row))
    if args.average and len(table) > 1:
        cells = []
        for m in range(len(marks)):
            columns = [[row[m][k] for row in table] for k in range(len(NAMES))]
            cells.append(" / ".join(f"{statistics.mean(c):.1f} ± {statistics.stdev(c):.1f}" for c in columns))
        print(f"mean ± std of {len(table)}", "|", " | ".join(cells))


if __name__ == "__main__":
    main()
