#!/usr/bin/env python3
"""modbus_session_test.py TUBEGUARD MODBUS_TANKS_SERVER SCENARIO_DIR: a session whose plant is
behind Modbus/TCP (tests/server/modbus_tanks_server: the paper's coupled tanks, float32
registers, stepped by each write of the input) against a real `tubeguard serve`:

- the paper's sensor attack (the session's own attack, on the received measurement of tank 1,
  no noise): its first alarm is that of `tubeguard run paper-fig3-tube-sensor-attack.json`
  within one step, and none comes before 50 s;
- the Modbus server killed (SIGKILL) mid-run and started again on the same port, the tanks where
  they were: the session counts the failure and the reconnection, records the missed steps, and
  goes on to its end with an alarm after the attack's start.

Nothing here measures wall time: every wait is for a state, bounded only to fail instead of hang.
"""

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def start_tanks(binary, tmp, port=0, resume=False):
    steps = os.path.join(tmp, "steps.csv")
    args = [binary, "--port", str(port), "--type", "float32", "--steps-file", steps]
    if resume:
        args.append("--resume")
    p = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    m = re.match(r"port (\d+)", line)
    if not m:
        sys.exit("the Modbus server said %r" % line)
    return p, int(m.group(1))


def start_server(binary, tmp):
    log_path = os.path.join(tmp, "serve.log")
    log = open(log_path, "w", encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "STATE_DIRECTORY"}
    server = subprocess.Popen([binary, "serve", "--listen", "127.0.0.1:0", "--no-state"],
                              stdout=subprocess.DEVNULL, stderr=log, env=env)
    log.close()
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline:
        with open(log_path, encoding="utf-8", errors="replace") as f:
            m = re.search(r"listening on (http://127\.0\.0\.1:\d+)", f.read())
        if m:
            return server, m.group(1)
        if server.poll() is not None:
            sys.exit("the server exited before listening")
        time.sleep(0.05)
    sys.exit("the server did not listen")


def request(url, method="GET", body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(url, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


def wait_for(url, sid, ok, what, limit=900):
    """The session's description once ok(description) holds."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        _, d = request("%s/v1/sessions/%s" % (url, sid))
        if ok(d):
            return d
        if d.get("state") == "failed":
            break
        time.sleep(0.05)
    sys.exit("FAIL waiting for %s: %s" % (what, json.dumps(d)[:2000]))


def session_document(scenario, port, timeout, duration):
    doc = json.loads(json.dumps(scenario))
    doc["name"] = "modbus-" + doc["name"]
    doc.pop("expect", None)
    doc["duration"] = duration
    f32 = lambda r: {"register": r, "type": "float32"}
    doc["plant"]["external"] = {
        "timeout": timeout,
        "modbus": {"host": "127.0.0.1", "port": port, "unit": 1,
                   "measurements": [f32(0), f32(2)], "inputs": [f32(10)], "poll": 0.02,
                   # A loaded machine may be slow to answer: no request is given up for time.
                   "response_timeout": 5.0}}
    return doc


def first_alarm(url, sid):
    _, r = request("%s/v1/sessions/%s/result" % (url, sid))
    alarms = r.get("alarms") or []
    return alarms[0]["t"] if alarms else None, r


def main():
    tubeguard, tanks_binary, scenarios = sys.argv[1:4]
    with open(os.path.join(scenarios, "paper-fig3-tube-sensor-attack.json")) as f:
        scenario = json.load(f)
    dt = scenario["plant"]["dt"]
    with tempfile.TemporaryDirectory() as tmp:
        # The simulated run it must agree with.
        sim = dict(scenario, duration=65.0)
        sim.pop("expect", None)
        path = os.path.join(tmp, "sim.json")
        with open(path, "w") as f:
            json.dump(sim, f)
        subprocess.run([tubeguard, "run", path, "--result", os.path.join(tmp, "sim-result.json"),
                        "--quiet"], check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(tmp, "sim-result.json")) as f:
            sim_alarm = json.load(f)["alarms"][0]["t"]
        print("simulated first alarm t = %.1f s" % sim_alarm)

        server, url = start_server(tubeguard, tmp)
        try:
            # 1. The paper's attack through Modbus.
            tanks, port = start_tanks(tanks_binary, os.path.join(tmp))
            status, d = request(url + "/v1/sessions", "POST",
                                session_document(scenario, port, 30.0, 65.0))
            check(status == 201, "a Modbus session is created (%d %s)" % (status, str(d)[:300]))
            sid = d["id"]
            d = wait_for(url, sid, lambda d: d.get("state") == "finished", "the run's end")
            t, result = first_alarm(url, sid)
            print("Modbus first alarm t = %s s, missed %d" % (t, d["external"]["missed"]))
            check(t is not None and abs(t - sim_alarm) <= dt + 1e-9,
                  "the first alarm is the simulated run's within one step")
            check(all(a["t"] >= 50.0 for a in result["alarms"]), "no alarm before the attack")
            check(d["external"]["modbus"]["reads"] >= 650, "a read a step")
            tanks.terminate()
            tanks.wait()

            # 2. The Modbus server killed and started again.
            os.makedirs(os.path.join(tmp, "restart"))
            tmp2 = os.path.join(tmp, "restart")
            tanks, port = start_tanks(tanks_binary, tmp2)
            status, d = request(url + "/v1/sessions", "POST",
                                session_document(scenario, port, 0.5, 65.0))
            sid = d["id"]
            wait_for(url, sid, lambda d: d["k"] >= 200, "step 200")
            tanks.send_signal(signal.SIGKILL)
            tanks.wait()
            wait_for(url, sid, lambda d: d["external"].get("modbus", {}).get("failures", 0) >= 1,
                     "the failure to be counted")
            tanks, _ = start_tanks(tanks_binary, tmp2, port, resume=True)
            d = wait_for(url, sid, lambda d: d.get("state") == "finished", "the run's end")
            m = d["external"]["modbus"]
            print("after the restart: %s; missed %d" % (json.dumps(m), d["external"]["missed"]))
            check(m["reconnects"] >= 1, "the client reconnected")
            check(m["failures"] >= 1, "the loss was counted")
            check(d["external"]["missed"] >= 1, "the steps without a measurement were missed")
            t, result = first_alarm(url, sid)
            check(t is not None and t >= 50.0, "the attack is detected after the restart")
            tanks.terminate()
            tanks.wait()
        finally:
            server.terminate()
            server.wait()
    if failures:
        sys.exit("%d check(s) failed" % len(failures))


if __name__ == "__main__":
    main()
