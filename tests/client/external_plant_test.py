#!/usr/bin/env python3
"""external_plant_test.py TUBEGUARD SCENARIO_DIR: tests/client/external_plant.py against a real
`tubeguard serve` on a free loopback port (with a token), for 65 s of plant time each run:

- the paper's sensor attack injected by the script (a red team on the plant's side), with sensor
  noise: an alarm in [50, 60) s, none before 50 s, every step in the record;
- the same attack by the server (an attack command), with noise: the same window;
- the script's attack without noise: the alarms, in order with their statistics, are those of
  `tubeguard run paper-fig3-tube-sensor-attack.json` up to 65 s (the script's tanks step as the
  engine's simulated plant does), when no step was missed;
- a wrong token: exit status 1, naming the 401.

Misses (a loaded machine may let the server's 1 s deadline pass) are tolerated and reported; the
exact comparison is then skipped. Nothing here measures wall time.
"""

import json
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
CLIENT = os.path.join(HERE, "external_plant.py")
TOKEN = "0123456789abcdefghijklmnopqrstuv"
DURATION = 65.0
ALARM = re.compile(r"^alarm t=(\d+\.\d) statistic=(\d+\.\d+)$")
SUMMARY = re.compile(r"^steps=(\d+) first_alarm=(\S+) alarms=(\d+) max_level=(\S+) missed=(\d+)$")

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def start_server(binary, tmp):
    """The server and its URL, from its "listening on URL" line."""
    log_path = os.path.join(tmp, "serve.log")
    env = {k: v for k, v in os.environ.items() if k != "STATE_DIRECTORY"}
    token_file = os.path.join(tmp, "token")
    with open(token_file, "w", encoding="utf-8") as f:
        f.write(TOKEN + "\n")
    os.chmod(token_file, 0o600)
    log = open(log_path, "w", encoding="utf-8")
    server = subprocess.Popen([binary, "serve", "--listen", "127.0.0.1:0", "--no-state",
                               "--token-file", token_file],
                              stdout=subprocess.DEVNULL, stderr=log, env=env)
    log.close()
    # However long a loaded machine takes to start it: the line comes, or the server exits.
    while True:
        with open(log_path, encoding="utf-8", errors="replace") as f:
            m = re.search(r"listening on (http://127\.0\.0\.1:\d+)", f.read())
        if m:
            return server, m.group(1)
        if server.poll() is not None:
            with open(log_path, encoding="utf-8", errors="replace") as f:
                sys.exit("the server exited with %d before listening:\n%s" % (server.returncode,
                                                                              f.read()))
        time.sleep(0.05)


def run_client(url, *args, token=TOKEN):
    p = subprocess.run([sys.executable, CLIENT, "--url", url, "--token", token,
                        "--duration", str(DURATION)] + list(args),
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return p.returncode, p.stdout, p.stderr


def parse(out):
    """[(t, statistic text)], the summary's fields."""
    alarms, summary = [], None
    for line in out.splitlines():
        if m := ALARM.match(line):
            alarms.append((float(m.group(1)), m.group(2)))
        elif m := SUMMARY.match(line):
            summary = {"steps": int(m.group(1)), "first_alarm": m.group(2),
                       "alarms": int(m.group(3)), "missed": int(m.group(5))}
    return alarms, summary


def attack_run(url, name, *args):
    rc, out, err = run_client(url, *args)
    check(rc == 0, "%s: exit status 0 (got %d; stderr: %s)" % (name, rc, err.strip()))
    alarms, summary = parse(out)
    print("     %s: %s" % (name, out.strip().splitlines()[-1] if out.strip() else "(no output)"))
    if summary is None:
        check(False, "%s: a summary line in:\n%s" % (name, out))
        return alarms, {"missed": -1}
    steps = int(round(DURATION / 0.1))
    check(summary["steps"] == steps, "%s: %d steps (got %d)" % (name, steps, summary["steps"]))
    check(summary["alarms"] == len(alarms), "%s: the summary counts the alarms printed" % name)
    if summary["missed"]:
        print("     %s: %d steps missed (the server's deadline passed)" % (name, summary["missed"]))
    before = [t for t, _ in alarms if t < 50.0]
    check(not before, "%s: no alarm before t = 50 s (got %s)" % (name, before[:5]))
    in_window = [t for t, _ in alarms if 50.0 <= t < 60.0]
    check(bool(in_window), "%s: an alarm in [50, 60) s (first: %s)" % (name, summary["first_alarm"]))
    if alarms:
        check(summary["first_alarm"] == "%.1f" % alarms[0][0],
              "%s: the summary's first alarm is the first printed" % name)
    return alarms, summary


def simulated_alarms(binary, scenario_dir, tmp):
    result = os.path.join(tmp, "fig3.json")
    subprocess.run([binary, "run", os.path.join(scenario_dir, "paper-fig3-tube-sensor-attack.json"),
                    "--quiet", "--result", result], check=True, stdout=subprocess.DEVNULL)
    with open(result, encoding="utf-8") as f:
        r = json.load(f)
    return [(round(a["t"], 1), "%.4f" % a["statistic"]) for a in r["alarms"]
            if a["t"] < DURATION - 1e-9]


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: external_plant_test.py TUBEGUARD SCENARIO_DIR")
    binary, scenario_dir = sys.argv[1], sys.argv[2]
    with tempfile.TemporaryDirectory() as tmp:
        server, url = start_server(binary, tmp)
        try:
            record = os.path.join(tmp, "record.json")
            plant_alarms, _ = attack_run(url, "attack by the plant", "--attack", "--record", record)
            with open(record, encoding="utf-8") as f:
                rec = json.load(f)
            ks = [e.get("k") for e in rec.get("exchanges", [])]
            check(rec.get("format") == "tubeguard-record" and ks == list(range(len(ks))) and
                  len(ks) == int(round(DURATION / 0.1)),
                  "the record: format tubeguard-record, exchanges k = 0..649 (got %d)" % len(ks))
            # The record replayed offline: the same inputs, bit for bit, and the same alarms.
            p = subprocess.run([binary, "replay", record], stdout=subprocess.PIPE, text=True)
            replayed = json.loads(p.stdout) if p.stdout else {}
            check(p.returncode == 0 and replayed.get("replay", {}).get("inputs_differ") == 0,
                  "tubeguard replay: every input as answered (exit %d)" % p.returncode)
            check([round(a["t"], 1) for a in replayed.get("alarms", [])] ==
                  [t for t, _ in plant_alarms], "tubeguard replay: the alarms of the live run")

            attack_run(url, "attack by the server", "--server-attack")

            alarms, summary = attack_run(url, "attack by the plant, no noise", "--attack",
                                         "--noise", "0")
            if summary["missed"] == 0:
                expected = simulated_alarms(binary, scenario_dir, tmp)
                check(alarms == expected,
                      "no noise: the alarms are tubeguard run's of paper-fig3 (%d, first %s; "
                      "got %d, first %s)" % (len(expected), expected[:1], len(alarms), alarms[:1]))
            else:
                print("     no noise: steps were missed, the comparison with the simulated run "
                      "is skipped")

            rc, out, err = run_client(url, "--attack", token="wrong-token-wrong-token")
            check(rc == 1 and "401" in err,
                  "a wrong token: exit status 1 naming HTTP 401 (got %d: %s)" % (rc, err.strip()))
        finally:
            server.terminate()
            server.wait()
    if failures:
        print("%d check(s) failed" % len(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
