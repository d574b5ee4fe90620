#!/usr/bin/env python3
"""The stage-wise method against Ipopt on a campaign: the paper's trade-off cut to 10 seeds.

usage: campaign_agreement_test.py TUBEGUARD CAMPAIGN WORK

Both methods run the campaign's grid (one campaign, the method a grid axis). At every point and
detector setting the two must give the same detection probability and mean delays within 1%.
"""
import csv
import json
import os
import shutil
import subprocess
import sys

SEEDS = 10
DELAY_REL = 0.01


def main():
    tubeguard, campaign, work = sys.argv[1:4]
    # A run before this one (ctest again in the same build) leaves its campaign behind.
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    with open(campaign) as f:
        doc = json.load(f)
    doc["base"] = os.path.join(os.path.dirname(os.path.abspath(campaign)), doc["base"])
    doc["seeds"]["count"] = SEEDS
    doc["grid"]["controller.solver.method"] = ["ipopt", "stagewise"]
    path = os.path.join(work, "campaign.json")
    with open(path, "w") as f:
        json.dump(doc, f)
    out = os.path.join(work, "out")
    rc = subprocess.run([tubeguard, "campaign", path, "--out", out, "--jobs", "2", "--quiet"],
                        stdout=subprocess.DEVNULL).returncode
    if rc != 0:
        print(f"FAIL: tubeguard campaign exited {rc}")
        return 1
    rows = {}
    with open(os.path.join(out, "summary.csv")) as f:
        for r in csv.DictReader(f):
            method = json.loads(r["controller.solver.method"])
            rows.setdefault((r["controller.tube.radius"], r["setting"]), {})[method] = r
    failed = 0
    for key, by in sorted(rows.items()):
        a, b = by.get("ipopt"), by.get("stagewise")
        if a is None or b is None:
            print(f"FAIL {key}: a method's row is missing")
            failed += 1
            continue
        if a["detection_probability"] != b["detection_probability"]:
            print(f"FAIL {key}: detection probability Ipopt {a['detection_probability']}, "
                  f"stage-wise {b['detection_probability']}")
            failed += 1
        da, db = a["delay_mean"], b["delay_mean"]
        if (da == "") != (db == ""):
            print(f"FAIL {key}: mean delay Ipopt {da!r}, stage-wise {db!r}")
            failed += 1
        elif da and abs(float(da) - float(db)) > DELAY_REL * abs(float(da)):
            print(f"FAIL {key}: mean delay Ipopt {da}, stage-wise {db} (more than 1% apart)")
            failed += 1
    print(f"{len(rows) - failed} of {len(rows)} (radius, setting) pairs agree")
    return 1 if failed or not rows else 0


if __name__ == "__main__":
    sys.exit(main())
