#!/usr/bin/python3
"""Per-frame comparison of two btrf_evaluate --csv files of the same frames (e.g. a model saved live by ~save_model
and one trained offline by btrf_train on the same frames): a markdown table of where each is within 5 cm / 5 deg,
and the figures on the frames both place.
usage: compare_models.py A.csv NAME_A B.csv NAME_B"""
import csv
import statistics
import sys


def load(path):
    rows = {}
    for r in csv.DictReader(open(path)):
        ok = r["success"] == "1"
        t = float(r["translation_cm"]) if ok and r["translation_cm"] else None
        d = float(r["rotation_deg"]) if ok and r["rotation_deg"] else None
        rows[r["frame"]] = (ok, t, d)
    return rows


def good(x):
    return x[0] and x[1] <= 5.0 and x[2] <= 5.0


def wrong(x):
    return x[0] and (x[1] > 25.0 or x[2] > 10.0)


a, b = load(sys.argv[1]), load(sys.argv[3])
na, nb = sys.argv[2], sys.argv[4]
frames = sorted(set(a) & set(b))
both = [f for f in frames if good(a[f]) and good(b[f])]
only_a = [f for f in frames if good(a[f]) and not good(b[f])]
only_b = [f for f in frames if good(b[f]) and not good(a[f])]
print("| | %s | %s |" % (na, nb))
print("|---|---|---|")
print("| frames | %d | %d |" % (len(frames), len(frames)))
print("| within 5 cm / 5 deg | %.1f %% | %.1f %% |" % (100.0 * sum(good(a[f]) for f in frames) / len(frames),
                                                    100.0 * sum(good(b[f]) for f in frames) / len(frames)))
print("| wrong accepted (> 25 cm or 10 deg) | %d | %d |" % (sum(wrong(a[f]) for f in frames),
                                                          sum(wrong(b[f]) for f in frames)))
print("| within 5 cm / 5 deg by this one only | %d | %d |" % (len(only_a), len(only_b)))
print("| both within: %d frames, median cm | %.2f | %.2f |" % (
    len(both), statistics.median(a[f][1] for f in both) if both else float("nan"),
    statistics.median(b[f][1] for f in both) if both else float("nan")))
print("| both within: median deg | %.2f | %.2f |" % (
    statistics.median(a[f][2] for f in both) if both else float("nan"),
    statistics.median(b[f][2] for f in both) if both else float("nan")))
