#!/usr/bin/env python3
"""A dataset folder (`tubeguard campaign FILE --samples --out DIR`) against itself: every run has
its samples file and its rows of labels.csv; at every step `attacks` > 0 exactly when a labelled
window covers it; ya/ua are non-zero only inside a value attack's window on that component, the
sensor path's y_lost/y_age only inside a sensor channel effect's window, the actuator path's
u_lost/u_age inside an actuator one's; labels.csv's counts are those recounted from the samples;
DATASET.md names every column of every header.

usage: dataset_check.py DIR RUNS
"""
import csv
import gzip
import io
import os
import sys

CHANNEL_EFFECTS = {"loss", "gilbert_elliott", "delay", "dos"}
failures = []


def fail(message):
    if len(failures) < 20:
        print("FAIL " + message)
    failures.append(message)


def read_samples(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt", newline="") as f:
        return list(csv.reader(f))


def component_columns(header, stem, index):
    # ya1, ya2 per output; ua alone for one input, else ua1, ua2.
    if stem + str(index + 1) in header:
        return [header.index(stem + str(index + 1))]
    if index == 0 and stem in header:
        return [header.index(stem)]
    return []


def main():
    folder, runs = sys.argv[1], int(sys.argv[2])
    samples_dir = os.path.join(folder, "samples")
    names = sorted(os.listdir(samples_dir))
    forms = {n[8:] for n in names}
    if len(forms) != 1 or forms - {".csv", ".csv.gz"}:
        fail("samples/ holds files of forms %s, not one of .csv or .csv.gz" % sorted(forms))
        return
    ext = forms.pop()
    expected = ["%08d%s" % (i, ext) for i in range(runs)]
    if names != expected:
        fail("samples/ holds %d files, expected %d (%s ... )" % (len(names), runs, expected[0]))

    with open(os.path.join(folder, "labels.csv"), newline="") as f:
        labels = list(csv.DictReader(f))
    by_run = {}
    for row in labels:
        by_run.setdefault(int(row["run"]), []).append(row)
    if sorted(by_run) != list(range(runs)):
        fail("labels.csv accounts for runs %s, expected 0..%d" % (sorted(by_run)[:5], runs - 1))

    with open(os.path.join(folder, "DATASET.md")) as f:
        datasheet = f.read()
    headers_seen = set()

    for run in range(runs):
        path = os.path.join(samples_dir, "%08d%s" % (run, ext))
        if not os.path.exists(path):
            continue
        rows = read_samples(path)
        header, steps = rows[0], rows[1:]
        if tuple(header) not in headers_seen:
            headers_seen.add(tuple(header))
            for column in header:
                if "`%s`" % column not in datasheet:
                    fail("DATASET.md does not list column %s (run %d)" % (column, run))
        col = {name: i for i, name in enumerate(header)}
        windows = [r for r in by_run.get(run, []) if r["attack"] != ""]
        covered = [0] * len(steps)
        value_ok = {}  # (column index) -> set of steps where non-zero is allowed
        sensor_path, actuator_path = set(), set()
        for w in windows:
            if w["first_step"] == "":
                continue
            first, last = int(w["first_step"]), int(w["last_step"])
            window = range(first, min(last, len(steps) - 1) + 1)
            for k in window:
                covered[k] += 1
            if w["profile"] in CHANNEL_EFFECTS:
                (sensor_path if w["channel"] == "sensor" else actuator_path).update(window)
                lost = late = 0
                lost_col, age_col = ("y_lost", "y_age") if w["channel"] == "sensor" else ("u_lost", "u_age")
                for k in window:
                    is_lost = float(steps[k][col[lost_col]]) != 0
                    lost += is_lost
                    late += (not is_lost) and float(steps[k][col[age_col]]) > 0
                if (int(w["lost_steps"]), int(w["late_steps"])) != (lost, late):
                    fail("run %d attack %s: labels.csv counts %s lost, %s late; the samples %d, %d"
                         % (run, w["attack"], w["lost_steps"], w["late_steps"], lost, late))
            else:
                stem = "ya" if w["channel"] == "sensor" else "ua"
                for c in component_columns(header, stem, int(w["index"])):
                    value_ok.setdefault(c, set()).update(window)
            if int(w["active_steps"]) != len(window):
                fail("run %d attack %s: %s active steps labelled, %d in the samples"
                     % (run, w["attack"], w["active_steps"], len(window)))
        for k, step in enumerate(steps):
            attacks = int(step[col["attacks"]])
            if (attacks > 0) != (covered[k] > 0):
                fail("run %d step %d: attacks = %d, %d labelled windows cover it"
                     % (run, k, attacks, covered[k]))
            for name, c in col.items():
                stem = name.rstrip("0123456789")
                if stem in ("ya", "ua") and float(step[c]) != 0 and k not in value_ok.get(c, ()):
                    fail("run %d step %d: %s = %s outside every value attack on it" % (run, k, name, step[c]))
            y_hit = float(step[col["y_lost"]]) != 0 or float(step[col["y_age"]]) > 0
            u_hit = float(step[col["u_lost"]]) != 0 or float(step[col["u_age"]]) > 0
            if y_hit and k not in sensor_path:
                fail("run %d step %d: the sensor path lost or delayed outside its windows" % (run, k))
            if u_hit and k not in actuator_path:
                fail("run %d step %d: the actuator path lost or delayed outside its windows" % (run, k))

    if failures:
        print("%d failure(s)" % len(failures))
        sys.exit(1)
    print("dataset consistent: %d runs, %d label rows, %d header(s)" % (runs, len(labels), len(headers_seen)))


main()
