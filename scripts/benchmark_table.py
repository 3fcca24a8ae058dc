#!/usr/bin/python3
"""The table of the benchmark scripts: the median over runs of each stage's median in btrf_benchmark outputs, per
thread count, with the ratio against the first configuration, and the first run's accuracy line.
   benchmark_table.py "TITLE" LABEL=FILE[,FILE...] LABEL=FILE[,FILE...] ...
Each LABEL's files are its runs (btrf_benchmark --threads 1,0 outputs)."""
import re
import statistics
import sys

STAGES = ["descriptors (WHT)", "forest (descent+backtrack)", "preemptive RANSAC", "refinement", "end to end"]


def parse(path):
    got, threads = {}, None
    for line in open(path):
        m = re.match(r"\s+baseline, (\d) thread", line)
        if m:
            threads = int(m.group(1))
        for s in STAGES:
            m = re.match(r"\s+" + re.escape(s) + r"\s+([\d.]+) ms", line)
            if m and threads:
                got[(threads, s)] = float(m.group(1))
        m = re.search(r"([\d.]+) % within 5 cm / 5 deg, median ([\d.]+) cm", line)
        if m and threads:
            got[(threads, "accuracy")] = f"{m.group(1)} %, {m.group(2)} cm"
    return got


def main():
    title, configs = sys.argv[1], [a.split("=", 1) for a in sys.argv[2:]]
    labels = [c[0] for c in configs]
    res = {label: [parse(f) for f in files.split(",")] for label, files in configs}
    runs = min(len(r) for r in res.values())
    print(f"{title}: median over {runs} runs of btrf_benchmark's medians (ms); ratio against {labels[0]}")
    for threads in (1, 2):
        print(f"{threads} thread{'s' if threads > 1 else ''}:" + "".join(f"  {label:>14}" for label in labels))
        for s in STAGES:
            med = {label: statistics.median(r[(threads, s)] for r in res[label]) for label in labels}
            print(f"  {s:28}" + "".join(f"  {med[l]:6.2f} ({med[l] / med[labels[0]]:.2f})" for l in labels))
        print(f"  {'frames in 5 cm / 5 deg, median':28}" + "".join(f"  {res[l][0][(threads, 'accuracy')]}" for l in labels))


if __name__ == "__main__":
    main()
