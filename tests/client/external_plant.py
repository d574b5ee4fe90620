#!/usr/bin/env python3
"""external_plant.py - the coupled tanks as an external plant of a tubeguard server.

    external_plant.py [--url URL] [--token TOKEN] [--scenario FILE] [--duration S]
                      [--attack | --server-attack] [--noise SIGMA] [--seed N]
                      [--timeout S] [--safe-input U] [--realtime] [--no-x-true]
                      [--record FILE] [--keep] [--quiet]

The script simulates the two coupled tanks itself (forward Euler, the equations and parameters
of engine/models/coupled_tanks.json: h1 + dt*(alpha1*u - alpha2*sqrt(h1)), h2 + dt*alpha2*(sqrt(h1)
- sqrt(h2)), both clamped at 0), with Gaussian noise on both level sensors, and lets the server
be its controller and detector: it creates a session whose plant is external, then for each step
k sends the measurement and applies the input it is answered with:

    POST /v1/sessions/{id}/measurements  {"k": 17, "y": [h1, h2], "x_true": [h1, h2]}
    -> {"k": 17, "u": [0.12], "alarm": false, "statistic": 0.013, "response": false, "missed": 0}

over one HTTP/1.1 keep-alive connection, as fast as the answers come (--realtime paces the steps
at dt). When the server's deadline (plant.external.timeout) passes without a measurement it
records a missed step and holds the input (or applies safe_input); the next measurement is then
answered 409 with the step it expects, and the tanks are stepped with that held input up to it.

The session document is the paper's demo (tube MPC, radius 0.01; CUSUM, delta 0.01, threshold
0.1; the sensor ramp on tank 1 from t = 50 s; x0 = [0, 0]), or --scenario FILE's (a coupled tanks
scenario: its plant, controller, detector, response and events go to the server, with
plant.external added; its noise and attacks stay here). Its attacks are injected
  --attack         by this script, into the measurement it sends (a red team on the plant's side:
                   the server sees only falsified readings);
  --server-attack  by the server, each sent as an attack command before the first step;
and with neither the run has no attack.

Each alarm is printed as it comes (`alarm t=51.3 statistic=0.1043`), then one summary line:

    steps=700 first_alarm=51.3 alarms=9 max_level=0.9412 missed=0

(first_alarm=none without one; max_level: the highest true level of either tank). --record FILE
saves the session's record (GET /v1/sessions/{id}/record), which `tubeguard replay` re-runs. The
session is deleted at the end (it counts against the server's --max-sessions) unless --keep.

Only the Python standard library is used. It has no WebSocket client, and writing one (the
opening handshake, masking and framing of RFC 6455) is beyond a short example, so this script
speaks HTTP only; the server's WebSocket endpoint (GET /v1/sessions/{id}/ws) exchanges the same
messages.

The server defaults to $TUBEGUARD_SERVER or http://127.0.0.1:8080, the token to $TUBEGUARD_TOKEN
(sent as Authorization: Bearer). Exit status: 0 the run went through; 1 the server answered an
error or could not be reached; 2 a usage error.
"""

import argparse
import http.client
import json
import math
import os
import random
import sys
import time
import urllib.parse

# The paper's demo (app/serve.cpp's, tests/scenarios/paper-fig4-tube-sensor-attack-noise.json).
DEMO = {
    "name": "external-coupled-tanks",
    "description": "The coupled tanks simulated by tests/client/external_plant.py: the paper's "
    "sensor attack on tank 1 from t = 50 s, tube MPC + CUSUM, sensor noise 0.002.",
    "plant": {"model": "coupled_tanks", "params": {"alpha1": 1.75, "alpha2": 0.1544},
              "dt": 0.1, "x0": [0.0, 0.0]},
    "controller": {"horizon": 20, "setpoint": [0.8, 0.8],
                   "tube": {"enabled": True, "radius": 0.01, "norm": "l2", "soft_penalty": 1e4}},
    "detector": {"type": "cusum", "delta": 0.01, "threshold": 0.1},
    "noise": {"sensor_std": [0.002, 0.002], "seed": 7},
    "attacks": [{"channel": "sensor", "index": 0, "start": 50.0,
                 "profile": {"type": "ramp", "slope": -0.02, "limit": -0.8}}],
}

# engine/models/coupled_tanks.json
ALPHA1, ALPHA2, DT = 1.75, 0.1544, 0.1
U_BOUNDS = (0.0, 1.0)
TIME_TOLERANCE = 1e-9  # engine::kTimeTolerance


class ServerError(Exception):
    """The server answered an error, or could not be reached."""


class UsageError(Exception):
    """A bad option or scenario."""


def step_time(k, dt):
    """engine::step_time: k * dt rounded to the nanosecond."""
    return round(k * dt * 1e9) / 1e9


class Tanks:
    """The coupled tanks' true state, stepped as the engine steps its own plant."""

    def __init__(self, x0, alpha1, alpha2, dt):
        self.h = [float(x0[0]), float(x0[1])]
        self.alpha1, self.alpha2, self.dt = alpha1, alpha2, dt

    def step(self, u):
        h1, h2 = self.h
        n1 = h1 + self.dt * (self.alpha1 * u - self.alpha2 * math.sqrt(h1))
        n2 = h2 + self.dt * self.alpha2 * (math.sqrt(h1) - math.sqrt(h2))
        # The model's clamp [0, null], as the engine applies it (an empty tank holds +0).
        self.h = [n if 0.0 < n else 0.0 for n in (n1, n2)]


class Attack:
    """One attack of the contract, evaluated as engine/attack.cpp does (the profiles a plant can
    compute alone: bias, ramp, sine, scale, series)."""

    def __init__(self, a, dt, here):
        if not isinstance(a, dict) or not isinstance(a.get("profile"), dict):
            raise UsageError("an attack needs a profile object: %s" % json.dumps(a)[:200])
        self.channel = a.get("channel", "sensor")
        self.index = int(a.get("index", 0))
        self.start = float(a.get("start", 0.0))
        self.end = a.get("end")
        self.profile = a["profile"]
        self.dt = dt
        kind = self.profile.get("type")
        if here and kind not in ("bias", "ramp", "sine", "scale", "series"):
            raise UsageError("a %r attack needs the server's history: use --server-attack" % kind)
        self.first_step = 0 if self.start <= 0 else math.ceil((self.start - TIME_TOLERANCE) / dt)

    def active(self, k):
        t = step_time(k, self.dt)
        if t < self.start - TIME_TOLERANCE:
            return False
        return self.end is None or t < self.end - TIME_TOLERANCE

    def value(self, k, clean):
        p = self.profile
        tau = step_time(k, self.dt) - self.start
        kind = p["type"]
        if kind == "bias":
            return p["value"]
        if kind == "ramp":
            v = p["slope"] * tau
            limit = p.get("limit")
            if limit is None:
                return v
            return max(v, limit) if limit < 0 else min(v, limit)
        if kind == "sine":
            return p["amplitude"] * math.sin(2.0 * math.pi * tau / p["period"] + p.get("phase", 0.0))
        if kind == "scale":
            return clean * (p["factor"] - 1.0)
        values = p["values"]
        m = max(k - self.first_step, 0)
        if m < len(values):
            return values[m]
        return values[-1] if p.get("hold", True) else 0.0

    def command(self):
        """The attack as the server's attack command."""
        cmd = {"cmd": "attack", "channel": self.channel, "index": self.index,
               "start": self.start, "profile": self.profile}
        if self.end is not None:
            cmd["duration"] = self.end - self.start
        return cmd


class Client:
    """One keep-alive connection to the server, opened again if the server closed it."""

    def __init__(self, url, token):
        u = urllib.parse.urlsplit(url)
        if u.scheme not in ("http", "https") or not u.hostname:
            raise UsageError("--url must be http://HOST:PORT or https://HOST:PORT, not %r" % url)
        self.https = u.scheme == "https"
        self.host, self.port = u.hostname, u.port or (443 if self.https else 80)
        self.prefix = u.path.rstrip("/")
        self.headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if token:
            self.headers["Authorization"] = "Bearer " + token
        self.conn = None

    def _connect(self):
        kind = http.client.HTTPSConnection if self.https else http.client.HTTPConnection
        self.conn = kind(self.host, self.port, timeout=60)

    def request(self, method, path, body=None):
        """(status, parsed JSON body or None). A dropped keep-alive connection is opened again
        once: every request here is safe to repeat (a measurement's retry is answered again)."""
        data = None if body is None else json.dumps(body).encode()
        for attempt in (0, 1):
            if self.conn is None:
                self._connect()
            try:
                self.conn.request(method, self.prefix + path, body=data, headers=self.headers)
                r = self.conn.getresponse()
                raw = r.read()
            except (http.client.HTTPException, OSError) as e:
                self.conn.close()
                self.conn = None
                if attempt == 1:
                    raise ServerError("%s %s: %s" % (method, path, e)) from e
                continue
            if r.getheader("Connection", "").lower() == "close":
                self.conn.close()
                self.conn = None
            try:
                return r.status, json.loads(raw) if raw else None
            except ValueError:
                return r.status, {"error": {"message": raw[:200].decode(errors="replace")}}
        raise AssertionError("unreachable")

    def expect(self, status, answer, method, path, ok=(200,)):
        if status not in ok:
            err = (answer or {}).get("error", {})
            raise ServerError("%s %s: HTTP %d %s: %s%s" % (
                method, path, status, err.get("code", ""), err.get("message", ""),
                " (at %s)" % err["path"] if err.get("path") else ""))
        return answer


def session_document(scenario, duration, timeout, safe_input):
    """What the server is sent: the scenario's sections for the controller's side, the plant made
    external; noise and attacks belong to the plant, here (unless the server is to attack)."""
    doc = {k: v for k, v in scenario.items() if k not in ("noise", "attacks", "expect", "pace")}
    plant = dict(doc.get("plant", {}))
    plant.pop("recorded", None)
    external = dict(plant.get("external", {}))
    external["timeout"] = timeout
    if safe_input is not None:
        external["safe_input"] = safe_input
    plant["external"] = external
    doc["plant"] = plant
    doc["duration"] = duration
    doc.setdefault("name", "external-coupled-tanks")
    return doc


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="The coupled tanks as an external plant of a tubeguard server (over HTTP).")
    p.add_argument("--url", default=os.environ.get("TUBEGUARD_SERVER", "http://127.0.0.1:8080"),
                   help="the server (default $TUBEGUARD_SERVER or http://127.0.0.1:8080)")
    p.add_argument("--token", default=os.environ.get("TUBEGUARD_TOKEN", ""),
                   help="a Bearer token (default $TUBEGUARD_TOKEN)")
    p.add_argument("--scenario", help="a coupled tanks scenario document (default: the demo)")
    p.add_argument("--duration", type=float, default=100.0, help="plant time, s (default 100)")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--attack", action="store_true",
                     help="inject the scenario's attacks here, into what is sent")
    who.add_argument("--server-attack", action="store_true",
                     help="have the server inject them (attack commands)")
    p.add_argument("--noise", type=float, help="sensor noise sigma (default: the scenario's, 0.002)")
    p.add_argument("--seed", type=int, help="the noise's seed (default: the scenario's, 7)")
    p.add_argument("--timeout", type=float, default=1.0,
                   help="the server's deadline for a measurement, s (default 1)")
    p.add_argument("--safe-input", type=float, help="the input the server applies on a miss")
    p.add_argument("--realtime", action="store_true", help="one step per dt of wall time")
    p.add_argument("--no-x-true", action="store_true", help="do not tell the server the true levels")
    p.add_argument("--record", help="save the session's record to this file")
    p.add_argument("--keep", action="store_true", help="do not delete the session at the end")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    a = p.parse_args(argv)
    if not a.duration > 0:
        p.error("--duration must be > 0")
    if not a.timeout > 0:
        p.error("--timeout must be > 0")
    return a


def load_scenario(args):
    if not args.scenario:
        return json.loads(json.dumps(DEMO))
    try:
        with open(args.scenario, encoding="utf-8") as f:
            s = json.load(f)
    except (OSError, ValueError) as e:
        raise UsageError("%s: %s" % (args.scenario, e)) from e
    model = s.get("plant", {}).get("model", "coupled_tanks") if isinstance(s, dict) else None
    if model != "coupled_tanks":
        raise UsageError("%s: this script simulates the coupled tanks, not %r"
                         % (args.scenario, model))
    return s


def run(args, out):
    scenario = load_scenario(args)
    plant_doc = scenario.get("plant", {})
    params = plant_doc.get("params", {})
    dt = float(plant_doc.get("dt", DT))
    tanks = Tanks(plant_doc.get("x0", [0.0, 0.0]), float(params.get("alpha1", ALPHA1)),
                  float(params.get("alpha2", ALPHA2)), dt)
    noise = scenario.get("noise", {})
    sigma = noise.get("sensor_std", [0.0, 0.0])
    sigma = [float(s) for s in (sigma if isinstance(sigma, list) else [sigma, sigma])]
    if args.noise is not None:
        sigma = [args.noise, args.noise]
    rng = random.Random(args.seed if args.seed is not None else noise.get("seed", 0))
    attacks = [Attack(a, dt, args.attack) for a in scenario.get("attacks", [])] \
        if (args.attack or args.server_attack) else []
    safe = None if args.safe_input is None else [args.safe_input]
    steps = int(round(args.duration / dt))

    client = Client(args.url, args.token)
    doc = session_document(scenario, step_time(steps, dt), args.timeout, safe)
    status, answer = client.request("POST", "/v1/sessions", doc)
    sid = client.expect(status, answer, "POST", "/v1/sessions", ok=(200, 201))["id"]
    base = "/v1/sessions/" + urllib.parse.quote(sid, safe="")
    for a in attacks if args.server_attack else []:
        status, answer = client.request("POST", base + "/commands", a.command())
        client.expect(status, answer, "POST", base + "/commands")

    def say(line):
        if not args.quiet:
            print(line, file=out, flush=True)

    say("session %s: %d steps of %g s, attack %s" % (
        sid, steps, dt, "here" if args.attack else "by the server" if args.server_attack else "none"))
    alarms, first_alarm, max_level, missed = 0, None, max(tanks.h), 0
    u = [0.0]  # what the pump holds before the first answer
    start = time.monotonic()
    k = 0
    measure_path = base + "/measurements"
    while k < steps:
        if args.realtime:
            wait = start + k * dt - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        clean = [h + s * rng.gauss(0.0, 1.0) for h, s in zip(tanks.h, sigma)]
        y = list(clean)
        ua = [0.0]
        for a in attacks if args.attack else []:
            if a.active(k):
                if a.channel == "sensor":
                    y[a.index] += a.value(k, clean[a.index])
                else:
                    ua[a.index] += a.value(k, u[a.index])
        msg = {"k": k, "y": y}
        if not args.no_x_true:
            msg["x_true"] = list(tanks.h)
        status, answer = client.request("POST", measure_path, msg)
        while status == 429:  # over external.max_rate: wait a little and send it again
            time.sleep(0.01)
            status, answer = client.request("POST", measure_path, msg)
        if status == 409 and "expected_k" in (answer or {}).get("error", {}):
            expected = answer["error"]["expected_k"]
            if not expected > k:
                client.expect(status, answer, "POST", measure_path)
            # The server missed steps k..expected-1 and held the input (or the safe one) there:
            # so did the pump.
            hold = safe if safe is not None else u
            for _ in range(k, expected):
                tanks.step(min(max(hold[0], U_BOUNDS[0]), U_BOUNDS[1]))
                max_level = max(max_level, *tanks.h)
            missed += expected - k
            say("missed k=%d..%d (t=%.1f..%.1f): the input held" % (
                k, expected - 1, step_time(k, dt), step_time(expected - 1, dt)))
            k = expected
            continue
        answer = client.expect(status, answer, "POST", measure_path)
        if answer.get("k") != k or not isinstance(answer.get("u"), list) or len(answer["u"]) != 1:
            raise ServerError("%s: for the measurement of k=%d, the answer %s"
                              % (measure_path, k, json.dumps(answer)[:200]))
        u = [float(v) for v in answer["u"]]
        missed = max(missed, int(answer.get("missed", 0)))
        t = step_time(k, dt)
        if answer.get("alarm"):
            alarms += 1
            if first_alarm is None:
                first_alarm = t
            say("alarm t=%.1f statistic=%.4f" % (t, answer.get("statistic", float("nan"))))
        applied = min(max(u[0] + ua[0], U_BOUNDS[0]), U_BOUNDS[1])
        tanks.step(applied)
        max_level = max(max_level, *tanks.h)
        k += 1

    if args.record:
        status, answer = client.request("GET", base + "/record")
        record = client.expect(status, answer, "GET", base + "/record")
        try:
            with open(args.record, "w", encoding="utf-8") as f:
                json.dump(record, f, indent=1)
                f.write("\n")
        except OSError as e:
            raise UsageError("%s: %s" % (args.record, e)) from e
    if not args.keep:
        status, answer = client.request("DELETE", base)
        client.expect(status, answer, "DELETE", base, ok=(200, 204))
    print("steps=%d first_alarm=%s alarms=%d max_level=%.4f missed=%d" % (
        steps, "none" if first_alarm is None else "%.1f" % first_alarm, alarms, max_level,
        missed), file=out, flush=True)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        run(args, sys.stdout)
    except UsageError as e:
        print("external_plant.py: %s" % e, file=sys.stderr)
        return 2
    except ServerError as e:
        print("external_plant.py: %s" % e, file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader of the output went away (| head)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
