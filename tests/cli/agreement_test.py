#!/usr/bin/env python3
"""The stage-wise method against Ipopt on every scenario of tests/scenarios.

usage: agreement_test.py TUBEGUARD SCENARIO_DIR ARTIFACTS WORK

At each scenario's own tol, the stage-wise run must end with Ipopt's exit status (the scenario's
expectations met or failed alike) and leave no more solves unconverged than Ipopt (whose run is
the one the scenario tests left in ARTIFACTS). Its first alarm and overflow must agree with
Ipopt's to 0.1 s; where they do not, both methods run again at tol 1e-9, where the answer no
longer depends on where each method stopped, and must agree there (exit status too). Scenarios without a controller or on recorded measurements are
skipped, and so are the *-stagewise ones, which are the stage-wise runs of others.
"""
import concurrent.futures
import csv
import json
import os
import subprocess
import sys

CONVERGED = ("solved", "acceptable")
TIGHT = 1e-9
SLACK = 0.1 + 1e-9


def run(tubeguard, doc, path):
    with open(path + ".json", "w") as f:
        json.dump(doc, f)
    rc = subprocess.run([tubeguard, "run", path + ".json", "--quiet", "--result",
                         path + ".result.json", "--samples", path + ".csv"],
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    return rc, read(path + ".result.json", path + ".csv")


def read(result_path, samples_path):
    with open(result_path) as f:
        result = json.load(f)
    with open(samples_path) as f:
        unconverged = sum(1 for r in csv.DictReader(f) if r["solver_status"] not in CONVERGED)
    overflow = result.get("overflow")
    return {"ok": result.get("ok"), "alarm": result.get("first_alarm"),
            "overflow": overflow["t"] if overflow else None, "unconverged": unconverged}


def near(a, b):
    return (a is None and b is None) or (a is not None and b is not None and abs(a - b) <= SLACK)


def with_solver(doc, **solver):
    d = json.loads(json.dumps(doc))
    d["controller"].setdefault("solver", {}).update(solver)
    return d


def check(tubeguard, name, doc, artifacts, work):
    problems = []
    ipopt = read(os.path.join(artifacts, name + ".json"), os.path.join(artifacts, name + ".csv"))
    rc, sw = run(tubeguard, with_solver(doc, method="stagewise"), os.path.join(work, name + ".sw"))
    if sw["ok"] != ipopt["ok"]:
        problems.append(f"exit status: Ipopt ok={ipopt['ok']}, stage-wise ok={sw['ok']} (rc {rc})")
    if sw["unconverged"] > ipopt["unconverged"]:
        problems.append(f"unconverged solves: Ipopt {ipopt['unconverged']}, "
                        f"stage-wise {sw['unconverged']}")
    if near(ipopt["alarm"], sw["alarm"]) and near(ipopt["overflow"], sw["overflow"]):
        return name, problems
    # Apart by a sample or more: each method stopped within tol of the answer, and the loop
    # amplified the difference. At a tight tol the two answers must agree.
    _, a = run(tubeguard, with_solver(doc, tol=TIGHT), os.path.join(work, name + ".ip-tight"))
    _, b = run(tubeguard, with_solver(doc, tol=TIGHT, method="stagewise"),
               os.path.join(work, name + ".sw-tight"))
    for key in ("ok", "alarm", "overflow"):
        same = a[key] == b[key] if key == "ok" else near(a[key], b[key])
        if not same:
            problems.append(f"at tol {TIGHT}: {key} Ipopt {a[key]}, stage-wise {b[key]}")
    return name, problems


def main():
    tubeguard, scenarios, artifacts, work = sys.argv[1:5]
    os.makedirs(work, exist_ok=True)
    jobs = []
    for file in sorted(os.listdir(scenarios)):
        name, ext = os.path.splitext(file)
        if ext != ".json" or name.endswith("-stagewise"):
            continue
        with open(os.path.join(scenarios, file)) as f:
            doc = json.load(f)
        plant = doc.get("plant")
        if "controller" not in doc or not isinstance(plant, dict) or "recorded" in plant:
            continue
        jobs.append((name, doc))
    failed = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        for name, problems in pool.map(lambda j: check(tubeguard, j[0], j[1], artifacts, work),
                                       jobs):
            for p in problems:
                print(f"FAIL {name}: {p}")
            failed += bool(problems)
    print(f"{len(jobs) - failed} of {len(jobs)} scenarios agree")
    return 1 if failed or not jobs else 0


if __name__ == "__main__":
    sys.exit(main())
