#!/usr/bin/env python3
"""Verdicts on the paper's Table VI claims, by the rule BENCHMARKS.md wrote before the runs.

Reads the table as `relnav table SOURCE SWEEPS... --format json` prints it (SOURCE: the
bundle folder, or a sweep set on a coordinator with `--server`), then for every claim
"A is better than B on a metric" prints **held** when the two rows' means differ in A's
favour by more than the sum of their sample standard deviations, **refuted** when they
differ by that much the other way, **not decided** otherwise; "A is comparable to B" is
held when the means differ by less than that sum and not decided otherwise. A row with
fewer seeds than `--seeds` is **pending**. Higher is better for SR and SD, lower for the
rest.

    python3 experiments/scripts/table6_claims.py experiments/results/table6
    python3 experiments/scripts/table6_claims.py --server http://127.0.0.1:8080
    python3 experiments/scripts/table6_claims.py --paper     # the same rule on the paper's figures
"""

import argparse
import json
import subprocess
import sys

ROWS = {
    "orca": "table6-orca",
    "dsoa": "table6-dsoa",
    "none": "table6-rl-no-prediction",
    "cv": "table6-rl-constant-velocity",
    "group_aware": "table6-group-aware",
    "crowdnav": "table6-crowdnav-plus-plus",
    "pairwise": "table6-ours-without-dhg-gr",
    "without_gr": "table6-ours-without-gr",
    "ours": "table6-ours",
    "oracle": "table6-oracle",
}
METRICS = ["sr_pct", "cr_pct", "itr_pct", "sd_m", "gi_pct"]
HIGHER_IS_BETTER = {"sr_pct", "sd_m"}

# (claim number, what the paper says, kind, A, B, metrics); "better": A better than B.
CLAIMS = [
    *[(1, "Ours beats every baseline", "better", "ours", base, METRICS)
      for base in ["orca", "dsoa", "none", "cv", "group_aware", "crowdnav"]],
    (2, "Ours is comparable to the Oracle", "comparable", "ours", "oracle", ["sr_pct", "cr_pct"]),
    (3, "group-wise reasoning helps (against Ours)", "better", "ours", "pairwise",
     ["cr_pct", "itr_pct", "gi_pct", "sd_m"]),
    (3, "group-wise reasoning helps (DHG alone, no GR in either)", "better", "without_gr", "pairwise",
     ["cr_pct", "itr_pct", "gi_pct", "sd_m"]),
    (4, "the group reward helps", "better", "ours", "without_gr", ["cr_pct", "itr_pct", "gi_pct", "sd_m"]),
    (4, "the group reward keeps SR", "comparable", "ours", "without_gr", ["sr_pct"]),
    (5, "constant-velocity predictions lower CR", "better", "cv", "none", ["cr_pct"]),
    (5, "learned predictions lower CR further", "better", "without_gr", "cv", ["cr_pct"]),
]


# The paper's Table VI (mean, +- as printed) for the metrics above, so that `--paper` shows
# what the same rule says of the paper's own figures (its seeds are not stated).
PAPER = {
    "orca": [(80.77, 1.93), (18.59, 1.82), (18.28, 0.82), (0.36, 0.02), (22.45, 1.51)],
    "dsoa": [(90.25, 0.98), (4.20, 0.68), (27.41, 1.01), (0.18, 0.02), (38.41, 2.12)],
    "none": [(83.02, 2.41), (16.63, 2.33), (7.21, 0.27), (0.32, 0.03), (9.91, 0.20)],
    "cv": [(84.11, 2.55), (15.63, 1.31), (4.01, 0.11), (0.29, 0.02), (8.98, 0.12)],
    "group_aware": [(91.68, 1.54), (7.93, 1.45), (3.42, 0.23), (0.33, 0.03), (8.79, 0.21)],
    "crowdnav": [(93.21, 1.31), (6.66, 1.30), (3.11, 0.10), (0.38, 0.02), (8.66, 0.14)],
    "pairwise": [(94.57, 1.21), (5.33, 1.33), (3.12, 0.10), (0.36, 0.03), (8.51, 0.18)],
    "without_gr": [(96.08, 0.61), (3.81, 0.55), (3.09, 0.10), (0.37, 0.02), (8.43, 0.12)],
    "ours": [(96.31, 0.53), (3.59, 0.50), (3.08, 0.08), (0.40, 0.02), (5.21, 0.11)],
    "oracle": [(97.28, 0.46), (3.07, 0.41), (3.01, 0.09), (0.42, 0.03), (4.29, 0.04)],
}


def paper_table(seeds):
    """The paper's figures as cells, each counted as `seeds` seeds."""
    return {
        (ROWS[row], metric): (mean, std, seeds)
        for row, figures in PAPER.items()
        for metric, (mean, std) in zip(METRICS, figures)
    }


def table(args):
    """The cells by (sweep, metric): (mean, std, n)."""
    source = [] if args.server else [args.bundle]
    command = [args.relnav, "table", *source, *ROWS.values(), "--metric", ",".join(METRICS), "--format", "json"]
    if args.server:
        command += ["--server", args.server]
    printed = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    cells = json.loads(printed)["cells"]
    return {(cell["row"][0], cell["metric"]): (cell["mean"], cell["std"], cell["n"]) for cell in cells}


def verdict(kind, metric, a, b, seeds):
    (mean_a, std_a, n_a), (mean_b, std_b, n_b) = a, b
    if n_a < seeds or n_b < seeds or std_a is None or std_b is None:
        return f"pending (n = {n_a}, {n_b})", None
    spread = std_a + std_b
    gain = mean_a - mean_b if metric in HIGHER_IS_BETTER else mean_b - mean_a
    # A tie (to float rounding of two-decimal figures) is not a difference.
    tie = 1e-9
    if kind == "comparable":
        return ("held" if abs(gain) < spread - tie else "not decided"), (gain, spread)
    if spread + tie < gain:
        return "held", (gain, spread)
    return ("refuted" if spread + tie < -gain else "not decided"), (gain, spread)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bundle", nargs="?", default="experiments/results/table6", help="a bundle folder")
    parser.add_argument("--server", help="read the sweeps from this coordinator's REST URL instead")
    parser.add_argument("--relnav", default="target/release/relnav", help="the relnav binary")
    parser.add_argument("--seeds", type=int, default=3, help="seeds a row needs before a verdict")
    parser.add_argument("--paper", action="store_true", help="judge the paper's own Table VI instead")
    args = parser.parse_args()
    if args.seeds < 2:
        parser.error("--seeds: the rule needs a standard deviation, so at least 2")
    cells = paper_table(args.seeds) if args.paper else table(args)
    missing = (float("nan"), 0.0, 0)
    for number, what, kind, a, b, metrics in CLAIMS:
        for metric in metrics:
            cell_a = cells.get((ROWS[a], metric), missing)
            cell_b = cells.get((ROWS[b], metric), missing)
            said, figures = verdict(kind, metric, cell_a, cell_b, args.seeds)
            shown = "" if figures is None else f": gain {figures[0]:+.2f}, spread {figures[1]:.2f}"
            relation = "~" if kind == "comparable" else ">"
            print(f"claim {number} ({what}): {a} {relation} {b} on {metric}: {said}{shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
