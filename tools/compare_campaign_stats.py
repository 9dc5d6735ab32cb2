#!/usr/bin/env python3
"""Checks a campaign's stats.json against SciPy and NumPy on its runs.csv.

    tools/compare_campaign_stats.py --deckland target/release/deckland

Runs a small built-in campaign, then recomputes from runs.csv the success rate's 95 % Wilson
interval (scipy.stats.binomtest(...).proportion_ci(method="wilson")) and the 50th, 95th and 99th
percentiles and the maximum of each touchdown figure (numpy.percentile, linear), over all runs
and per value of each choice input, and compares them with stats.json.
"""
import argparse
import csv
import json
import subprocess
import sys
import tempfile

import numpy as np
from scipy.stats import binomtest

FIGURES = {
    "vertical_speed_mps": ["contact_vertical_speed_mps", "touchdown_vertical_speed_mps"],
    "horizontal_speed_mps": ["contact_horizontal_speed_mps", "touchdown_horizontal_speed_mps"],
    "lateral_error_m": ["contact_lateral_error_m", "touchdown_lateral_error_m"],
    "time_to_land_s": ["touchdown_time_s"],
}


def check_group(rows, stats, label):
    n = len(rows)
    landed = sum(r["landed"] == "true" for r in rows)
    assert stats["runs"] == n and stats["landed"] == landed, label
    ci = binomtest(landed, n).proportion_ci(0.95, method="wilson")
    low, high = stats["success_interval_95"]
    assert abs(low - ci.low) < 1e-12 and abs(high - ci.high) < 1e-12, (label, low, high, ci)
    for name, columns in FIGURES.items():
        values = []
        for r in rows:
            cell = next((r[c] for c in columns if r.get(c)), "")
            if cell:
                values.append(float(cell))
        figure = stats["figures"][name]
        assert figure["samples"] == len(values), (label, name)
        if not values:
            continue
        for key, q in (("p50", 50), ("p95", 95), ("p99", 99), ("max", 100)):
            expected = float(np.percentile(values, q))
            assert abs(figure[key] - expected) <= 1e-12 * max(1.0, abs(expected)), (
                label, name, key, figure[key], expected)


MIXED = """name = "mixed"
description = "landings and timeouts, for the statistics check"
scenario = "paper-oscillating"
runs = 200
seed = 5
[set]
"vehicle.actuators" = "ideal"
[inputs]
"duration_s" = "uniform(15, 40)"
"initial.height_m" = "uniform(3, 6)"
"controller.k3_mps" = "choice([4.0, 6.0, 8.0])"
"""


def run_and_check(deckland, campaign, runs):
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([deckland, "campaign", campaign, "--runs", runs, "--out", out],
                       check=True, stderr=subprocess.DEVNULL)
        with open(f"{out}/runs.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        with open(f"{out}/stats.json") as f:
            stats = json.load(f)
    check_group(rows, stats, "all runs")
    groups = 0
    for key, split in stats["by_input"].items():
        for value, group in split.items():
            check_group([r for r in rows if r[key] == value], group, f"{key}={value}")
            groups += 1
    landed = sum(r["landed"] == "true" for r in rows)
    print(f"{campaign}: stats.json of {len(rows)} runs ({landed} landed) agrees with SciPy's "
          f"Wilson interval and NumPy's percentiles, overall and in {groups} groups")
    return landed, len(rows)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--deckland", required=True)
    parser.add_argument("--campaign", default="paper-robustness")
    parser.add_argument("--runs", default="300")
    args = parser.parse_args()
    run_and_check(args.deckland, args.campaign, args.runs)
    with tempfile.TemporaryDirectory() as folder:
        path = f"{folder}/mixed.toml"
        with open(path, "w") as f:
            f.write(MIXED)
        landed, runs = run_and_check(args.deckland, path, "200")
    assert 0 < landed < runs, "the mixed campaign should have both landings and failures"

if __name__ == "__main__":
    sys.exit(main())
