#!/usr/bin/env python3
"""The windowed training-curve figures of BENCHMARKS.md's compact-vs-crowdnav tables.

For each `metrics.tsv` of a local `relnav run nav.train --out DIR` (columns step, name,
value after a header), prints return / SR / CR / TR (%) at each mark: the mean of the
logged last-100-episode figures (`train_return`, `train_sr_pct`, `train_cr_pct`,
`train_tr_pct`) over the `--window` env steps before the mark.

    python3 experiments/scripts/nav_curve_windows.py runs/cv-*/metrics.tsv --marks 100000,200000,300000,400000,500000
"""

import argparse
import collections
import math

NAMES = ["train_return", "train_sr_pct", "train_cr_pct", "train_tr_pct"]


def read(path):
    points = collections.defaultdict(list)
    with open(path) as tsv:
        next(tsv)
        for line in tsv:
            step, name, value = line.rstrip("\n").split("\t")[:3]
            points[name].append((float(step), float(value)))
    return points


def window_mean(points, mark, window):
    values = [value for step, value in points if mark - window < step <= mark]
    return sum(values) / len(values) if values else math.nan


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tsv", nargs="+", help="metrics.tsv files")
    parser.add_argument("--marks", default="100000,200000,300000,400000,500000", help="env step marks, comma-separated")
    parser.add_argument("--window", type=float, default=100_000, help="env steps averaged before each mark")
    args = parser.parse_args()
    marks = [float(mark) for mark in args.marks.split(",")]
    for path in args.tsv:
        points = read(path)
        cells = [" / ".join(f"{window_mean(points[name], mark, args.window):.1f}" for name in NAMES) for mark in marks]
        print(path, "|", " | ".join(cells))


if __name__ == "__main__":
    main()
