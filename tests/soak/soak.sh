#!/usr/bin/env bash
# Soak test of `tubeguard serve` (not a CI test): for DURATION, a bounded mix of normal and
# hostile clients, watching the server's memory, descriptors and threads for growth.
#
#   tests/soak/soak.sh [--every S] [--workers N] [--seed N] [--max-samples N]
#                      [TUBEGUARD_BINARY [DURATION]]
#
#   TUBEGUARD_BINARY   default build/tubeguard
#   DURATION           seconds, or with a unit: 90s, 30m, 2h (default 30m)
#   --every S          seconds between two sample lines (default 10)
#   --workers N        client threads running session lifetimes and malformed requests
#                      (default 4); idle sockets and abandoned streams are held on top, at
#                      most 16 and 8 at a time
#   --seed N           seed of the mix (default 1), so that a run can be repeated
#   --max-samples N    the server's --max-samples (default 2000): a session's memory is then
#                      bounded whatever its lifetime, so that the biggest answers (samples as
#                      JSON) are reached early and a rise of RSS later is not a new record
#                      answer but a leak
#
# The server runs with MALLOC_ARENA_MAX=2 unless the environment sets it: with glibc's default
# (up to 8 arenas a core, each keeping its high-water mark) RSS climbs in steps for minutes as
# threads meet in malloc, which looks like growth and is not.
#
# The mix: sessions created and deleted (pace "max", "manual" and 10), commands (attack, set,
# stop_attack, ack_alarm, pause/resume, step, pace), event streams read for a while or opened,
# never read and abandoned, plots, samples as CSV and JSON, alarms, command logs, /metrics,
# short runs, and malformed requests (invalid UTF-8 bodies, raw bytes in paths, unknown routes
# and methods, oversized headers, truncated requests, garbage, half-open and idle sockets).
# Every loop is bounded in count and every request in time; everything talks to 127.0.0.1.
#
# Every S seconds a line: elapsed, RSS, open descriptors, threads, sessions, steps, requests
# done and the non-2xx answers by status (transport outcomes by name: "closed" when the server
# closed without an answer, as it does for truncated requests). At the end: each series'
# first, last and max, and a verdict: "flat", or "growing" when (from readings every second)
# the last quarter's mean RSS is more than 10% over the second quarter's, its mean descriptor
# count more than 5 over, its thread count above the second quarter's, the descriptors once
# the load is gone more than 3 over those before it, or sessions are left over.
#
# Exit status: 0 flat, 1 the server died (or did not start, or did not exit 0 on SIGTERM at
# the end), 2 bad usage, 3 growing. Needs bash, curl and python3 (standard library only).
set -uo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
every=10
workers=4
seed=1
max_samples=2000
usage() { sed -n '5,18p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit "${1:-2}"; }
while [[ $# -gt 0 ]]; do
  case $1 in
    --every) every=${2:-}; shift 2 ;;
    --workers) workers=${2:-}; shift 2 ;;
    --seed) seed=${2:-}; shift 2 ;;
    --max-samples) max_samples=${2:-}; shift 2 ;;
    -h | --help) usage 0 ;;
    --*) echo "soak.sh: unknown option $1" >&2; usage ;;
    *) break ;;
  esac
done
bin=${1:-$root/build/tubeguard}
duration=${2:-30m}
case $duration in
  *h) seconds=$((${duration%h} * 3600)) ;;
  *m) seconds=$((${duration%m} * 60)) ;;
  *s) seconds=${duration%s} ;;
  *) seconds=$duration ;;
esac 2>/dev/null
[[ $seconds =~ ^[0-9]+$ && $seconds -gt 0 ]] || { echo "soak.sh: bad duration '$duration'" >&2; exit 2; }
[[ $every =~ ^[0-9]+$ && $every -gt 0 ]] || { echo "soak.sh: bad --every '$every'" >&2; exit 2; }
[[ $workers =~ ^[0-9]+$ && $workers -gt 0 && $workers -le 64 ]] ||
  { echo "soak.sh: --workers must be 1 to 64" >&2; exit 2; }
[[ $seed =~ ^[0-9]+$ ]] || { echo "soak.sh: bad --seed '$seed'" >&2; exit 2; }
[[ $max_samples =~ ^[0-9]+$ ]] || { echo "soak.sh: bad --max-samples '$max_samples'" >&2; exit 2; }
[[ -x $bin ]] || { echo "soak.sh: no executable at $bin (build it first)" >&2; exit 2; }
for tool in curl python3; do
  command -v "$tool" >/dev/null || { echo "soak.sh: $tool is required" >&2; exit 2; }
done

tmp=$(mktemp -d)
log=$tmp/server.log
pid=""
# True while PID runs (a zombie, exited but not yet waited for, passes `kill -0`).
running() {
  local st
  st=$(sed 's/.*) //' "/proc/$1/stat" 2>/dev/null | cut -c1)
  [[ -n $st && $st != Z && $st != X ]]
}
cleanup() {
  if [[ -n $pid ]]; then
    kill -TERM "$pid" 2>/dev/null
    for _ in $(seq 100); do running "$pid" || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
died() {
  echo "soak.sh: $*" >&2
  echo "--- the server's log, last 40 lines:" >&2
  tail -n 40 "$log" >&2
  exit 1
}

# Without any state on disk when the server can keep some.
args=(serve --listen 127.0.0.1:0 --max-samples "$max_samples")
help=$("$bin" --help 2>&1)
grep -q -- '--no-state' <<<"$help" && args+=(--no-state)
MALLOC_ARENA_MAX=${MALLOC_ARENA_MAX:-2} "$bin" "${args[@]}" 2>"$log" &
pid=$!
port=
for _ in $(seq 300); do
  port=$(sed -n 's#.*listening on http://127\.0\.0\.1:\([0-9][0-9]*\).*#\1#p' "$log" | head -n1)
  [[ -n $port ]] && break
  running "$pid" || died "the server exited before listening"
  sleep 0.1
done
[[ -n $port ]] || died "the server did not say 'listening on' within 30 s"
health=$(curl -fsS --max-time 10 "http://127.0.0.1:$port/v1/health") || died "GET /v1/health failed"
echo "soak: $("$bin" --version 2>&1 | head -n1), pid $pid, http://127.0.0.1:$port," \
  "${seconds} s, a line every ${every} s, $workers workers, seed $seed;" \
  "MALLOC_ARENA_MAX=${MALLOC_ARENA_MAX:-2} ${args[*]}"
echo "soak: health $health"

python3 - "$port" "$pid" "$seconds" "$every" "$workers" "$seed" <<'PY'
import collections
import http.client
import json
import os
import random
import socket
import sys
import threading
import time

PORT, PID, SECONDS, EVERY, WORKERS, SEED = (int(a) for a in sys.argv[1:7])
HOST = "127.0.0.1"
TIMEOUT = 60  # every request, every socket operation
MAX_IDLE, MAX_ABANDONED = 16, 8

stop = threading.Event()
lock = threading.Lock()
done = 0
outcomes = collections.Counter()  # non-2xx statuses and transport outcomes


def record(status):
    global done
    with lock:
        done += 1
        if not (isinstance(status, int) and 200 <= status < 300):
            outcomes[status] += 1


def transport(e):
    if isinstance(e, socket.timeout):
        return "timeout"
    if isinstance(e, (ConnectionResetError, BrokenPipeError)):
        return "reset"
    if isinstance(e, ConnectionRefusedError):
        return "refused"
    if isinstance(e, (http.client.RemoteDisconnected, http.client.IncompleteRead)):
        return "closed"
    return type(e).__name__


class Client:
    """A keep-alive HTTP/1.1 client; reconnects after the server closed."""

    def __init__(self):
        self.conn = None

    def request(self, method, path, body=None, ctype=None, headers=None):
        h = dict(headers or {})
        if ctype:
            h["Content-Type"] = ctype
        if isinstance(body, (dict, list)):
            body = json.dumps(body)
            h["Content-Type"] = "application/json"
        try:
            if self.conn is None:
                self.conn = http.client.HTTPConnection(HOST, PORT, timeout=TIMEOUT)
            self.conn.request(method, path, body=body, headers=h)
            r = self.conn.getresponse()
            data = r.read()
            if r.will_close:
                self.close()
            record(r.status)
            return r.status, data
        except (OSError, http.client.HTTPException) as e:
            self.close()
            record(transport(e))
            return None, b""

    def json(self, method, path, body=None):
        status, data = self.request(method, path, body)
        try:
            return status, json.loads(data) if data else None
        except ValueError:
            return status, None

    def close(self):
        if self.conn is not None:
            self.conn.close()
            self.conn = None


def connect():
    s = socket.create_connection((HOST, PORT), timeout=TIMEOUT)
    s.settimeout(TIMEOUT)
    return s


def raw(data, half_close=True, read=True):
    """Writes bytes on a fresh connection; records the status line of the answer, if any."""
    try:
        s = connect()
    except OSError as e:
        record(transport(e))
        return
    try:
        try:
            s.sendall(data)
        except OSError:
            pass  # the server may answer (413, 431) and close before taking everything
        if half_close:
            try:
                s.shutdown(socket.SHUT_WR)
            except OSError:
                pass
        if not read:
            return
        got = b""
        s.settimeout(15)
        while len(got) < 1 << 16:
            try:
                chunk = s.recv(65536)
            except socket.timeout:
                break
            except OSError:
                break
            if not chunk:
                break
            got += chunk
        statuses = [int(line.split()[1]) for line in got.split(b"\r\n")
                    if line.startswith(b"HTTP/1.") and len(line.split()) > 1
                    and line.split()[1].isdigit()]
        if not statuses:
            record("closed")
        for st in statuses:
            record(st)
    finally:
        s.close()


# ---- Held sockets: idle ones and abandoned streams ------------------------------------------

held_lock = threading.Lock()
idle = []       # (socket, close_at)
abandoned = []  # (socket, close_at)


def hold(pool, limit, s, seconds):
    with held_lock:
        while len(pool) >= limit:
            old, _ = pool.pop(0)
            old.close()
        pool.append((s, time.monotonic() + seconds))


def reap(force=False):
    now = time.monotonic()
    with held_lock:
        for pool in (idle, abandoned):
            keep = []
            for s, at in pool:
                if force or at <= now:
                    if random.random() < 0.3:  # sometimes a reset rather than a FIN
                        try:
                            s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER,
                                         b"\x01\x00\x00\x00\x00\x00\x00\x00")
                        except OSError:
                            pass
                    s.close()
                else:
                    keep.append((s, at))
            pool[:] = keep


def idle_socket(rng):
    """Half-open and idle connections: nothing sent, part of a head, a half-close, or a
    keep-alive connection left idle after one answer. Held 1-20 s: some past the server's
    10 s header timeout."""
    try:
        s = connect()
    except OSError as e:
        record(transport(e))
        return
    kind = rng.randrange(4)
    try:
        if kind == 1:
            s.sendall(b"GET /v1/health HTTP/1.1\r\nHo")
        elif kind == 2:
            s.sendall(b"GET /v1/heal")
            s.shutdown(socket.SHUT_WR)
        elif kind == 3:
            s.sendall(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n")
    except OSError:
        pass
    hold(idle, MAX_IDLE, s, rng.uniform(1, 20))


def sse_open(sid, every):
    s = connect()
    head = b""
    try:
        s.sendall(("GET /v1/sessions/%s/stream?every=%d HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                   "Accept: text/event-stream\r\n\r\n" % (sid, every)).encode())
        while b"\r\n\r\n" not in head and len(head) < 8192:
            chunk = s.recv(4096)
            if not chunk:
                break
            head += chunk
    except OSError:
        s.close()
        raise
    line = head.split(b"\r\n", 1)[0].split()
    status = int(line[1]) if len(line) > 1 and line[1].isdigit() else "closed"
    record(status)
    return s, status, head.split(b"\r\n\r\n", 1)[1] if b"\r\n\r\n" in head else b""


def stream_read(sid, rng):
    """Reads up to 30 events or for up to 5 s, then hangs up."""
    try:
        s, status, rest = sse_open(sid, rng.choice([1, 5, 20]))
    except OSError as e:
        record(transport(e))
        return
    try:
        if status != 200:
            return
        s.settimeout(1)
        deadline = time.monotonic() + rng.uniform(0.2, 5)
        events = rest.count(b"\n\n")
        while events < 30 and time.monotonic() < deadline:
            try:
                chunk = s.recv(16384)
            except socket.timeout:
                continue
            if not chunk:
                break
            events += chunk.count(b"\n\n")
    except OSError:
        pass
    finally:
        s.close()


def stream_abandon(sid, rng):
    """Opens a stream and never reads it: the server must drop events, not hold them."""
    try:
        s, status, _ = sse_open(sid, rng.choice([1, 1, 10]))
    except OSError as e:
        record(transport(e))
        return
    if status == 200:
        hold(abandoned, MAX_ABANDONED, s, rng.uniform(5, 30))
    else:
        s.close()


# ---- Session lifetimes ----------------------------------------------------------------------

def document(rng, pace):
    doc = {"name": "soak-%s" % pace, "plant": {"x0": [0.8, 0.8]}, "pace": pace}
    if rng.random() < 0.5:
        doc["noise"] = {"sensor_std": [0.002, 0.002], "seed": rng.randrange(1000)}
    if pace == "max" and rng.random() < 0.5:
        doc["duration"] = rng.choice([3.0, 10.0, 30.0])  # finishes while the soak works on it
    if rng.random() < 0.3:
        doc["attacks"] = [{"channel": "sensor", "index": 0, "start": 1.0,
                           "profile": {"type": "bias", "value": -0.1}}]
    return doc


def command(c, sid, rng):
    kind = rng.choice(["attack", "attack", "set", "pause_resume", "step", "step", "pace",
                       "stop_attack", "ack_alarm"])
    path = "/v1/sessions/%s/commands" % sid
    if kind == "attack":
        profile = rng.choice([{"type": "bias", "value": rng.choice([-0.2, -0.05, 0.1])},
                              {"type": "sine", "amplitude": 0.2, "period": 2.0}])
        c.request("POST", path, {"cmd": "attack", "channel": rng.choice(["sensor", "actuator"]),
                                 "index": 0, "profile": profile,
                                 "duration": rng.choice([1, 5, 20])})
    elif kind == "set":
        c.request("POST", path, {"cmd": "set", "params": {
            "controller.tube.radius": rng.choice([0.01, 0.02, 0.03]),
            "detector.threshold": rng.choice([0.1, 0.2, 0.3])}})
    elif kind == "pause_resume":
        c.request("POST", path, {"cmd": "pause"})
        if rng.random() < 0.7:
            c.request("POST", path, {"cmd": "step", "n": rng.randint(1, 10)})
        c.request("POST", path, {"cmd": "resume"})
    elif kind == "step":
        c.request("POST", path, {"cmd": "step", "n": rng.choice([1, 5, 20, 50])})
    elif kind == "pace":
        c.request("POST", path, {"cmd": "pace", "pace": rng.choice(["max", "manual", 10, 1])})
    elif kind == "stop_attack":
        c.request("POST", path, {"cmd": "stop_attack", "id": 0})
    else:
        c.request("POST", path, {"cmd": "ack_alarm"})


def session_life(c, rng):
    pace = rng.choice(["max", "manual", 10])
    status, body = c.json("POST", "/v1/sessions", document(rng, pace))
    if status != 201 or not isinstance(body, dict) or "id" not in body:
        return
    sid = body["id"]
    base = "/v1/sessions/" + sid
    try:
        for _ in range(rng.randint(5, 30)):
            if stop.is_set():
                break
            op = rng.random()
            if op < 0.35:
                command(c, sid, rng)
            elif op < 0.45:
                c.request("GET", base)
            elif op < 0.55:
                c.request("GET", base + rng.choice(["/samples?format=csv", "/samples?format=csv&every=10",
                                                    "/samples?format=json&from=5&to=50",
                                                    "/samples"]))
            elif op < 0.62:
                c.request("GET", base + rng.choice(["/alarms", "/commands", "/result"]))
            elif op < 0.70:
                c.request("GET", base + rng.choice([
                    "/plot.png?width=320&height=240",
                    "/plot.png?width=640&height=480&theme=dark&panels=levels,input,residual,cusum,attack",
                    "/plot.png"]))
            elif op < 0.78:
                stream_read(sid, rng)
            elif op < 0.84:
                stream_abandon(sid, rng)
            elif op < 0.90:
                c.request("GET", "/metrics")
            else:
                c.request("GET", rng.choice(["/v1/sessions", "/v1/health"]))
            time.sleep(rng.uniform(0, 0.05))
    finally:
        c.request("DELETE", base)


def short_run(c, rng):
    doc = document(rng, "max")
    del doc["pace"]
    doc["duration"] = rng.choice([0.1, 1.0, 3.0])
    status, body = c.json("POST", "/v1/runs", doc)
    if isinstance(body, dict) and isinstance(body.get("session"), str):
        c.request("DELETE", "/v1/sessions/" + body["session"])


# ---- Malformed requests ---------------------------------------------------------------------

def malformed(c, rng):
    kind = rng.randrange(13)
    if kind == 0:  # invalid UTF-8 in a JSON body
        c.request("POST", "/v1/sessions", b'{"name": "\xff\xfe\xc3\x28", "pace": "manual"}',
                  "application/json")
    elif kind == 1:
        c.request("POST", "/v1/sessions/%016x/commands" % rng.getrandbits(64),
                  b'{"cmd": "\xed\xa0\x80"}', "application/json")
    elif kind == 2:  # raw bytes in the path
        raw(b"GET /v1/sessions/\xff\xfe\x80%00%zz/../plot.png HTTP/1.1\r\nHost: x\r\n"
            b"Connection: close\r\n\r\n")
    elif kind == 3:
        raw(b"GET /v1/\x01\x7f\x00x HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    elif kind == 4:  # unknown routes and methods
        c.request(rng.choice(["GET", "POST", "PUT", "DELETE", "PATCH"]),
                  rng.choice(["/", "/v2/health", "/v1/nothing", "/v1/sessions/x/y/z",
                              "/v1/sessions/%s" % ("a" * 300), "/metrics?x=%ff",
                              "/v1/sessions?%%%"]))
    elif kind == 5:  # oversized headers: one huge, or very many
        if rng.random() < 0.5:
            raw(b"GET /v1/health HTTP/1.1\r\nHost: x\r\nX-Pad: " + b"a" * (1 << 17) +
                b"\r\nConnection: close\r\n\r\n")
        else:
            raw(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n" +
                b"".join(b"X-H%d: v\r\n" % i for i in range(5000)) + b"\r\n")
    elif kind == 6:  # truncated: head cut off, then a half-close or an abrupt close
        raw(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\nContent-Type: appl",
            half_close=rng.random() < 0.5, read=rng.random() < 0.5)
    elif kind == 7:  # truncated: the body shorter than its Content-Length
        raw(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: 1000\r\n\r\n{\"name\": \"trunc",
            half_close=rng.random() < 0.5, read=rng.random() < 0.5)
    elif kind == 8:  # garbage
        raw(bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 4096))))
    elif kind == 9:  # a huge announced body
        raw(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Content-Length: 99999999999\r\n\r\n{")
    elif kind == 10:  # broken chunked encoding
        raw(b"POST /v1/runs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
            b"Transfer-Encoding: chunked\r\n\r\nzz\r\n{}\r\n0\r\n\r\n")
    elif kind == 11:  # pipelined: 20 requests in one write
        raw(b"GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n" * 19 +
            b"GET /metrics HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    else:  # JSON that is not a document, NaN, deep nesting
        c.request("POST", "/v1/sessions", rng.choice([
            b"[1, 2, 3]", b'{"name": "n", "duration": NaN}', b"[" * 10000 + b"]" * 10000,
            b'{"name": "n", "duration": 1e999}', b""]), "application/json")


def worker(n):
    rng = random.Random(SEED * 1000 + n)
    c = Client()
    while not stop.is_set():
        r = rng.random()
        try:
            if r < 0.45:
                session_life(c, rng)
            elif r < 0.50:
                short_run(c, rng)
            elif r < 0.90:
                malformed(c, rng)
            else:
                idle_socket(rng)
        except Exception as e:  # a client bug must not end the soak silently
            record("client-" + type(e).__name__)
        time.sleep(rng.uniform(0, 0.05))
    c.close()


# ---- Watching the server --------------------------------------------------------------------

def proc():
    """RSS (MiB), descriptors and threads of the server; None once it is gone."""
    try:
        with open("/proc/%d/status" % PID) as f:
            st = dict(line.split(":", 1) for line in f if ":" in line)
        if st.get("State", "").strip().startswith(("Z", "X")):
            return None
        fds = len(os.listdir("/proc/%d/fd" % PID))
        return int(st["VmRSS"].split()[0]) / 1024.0, fds, int(st["Threads"])
    except (OSError, KeyError, ValueError):
        return None


def server_counts():
    """Sessions (from /v1/health) and closed-loop steps (from /metrics)."""
    sessions = steps = None
    try:
        conn = http.client.HTTPConnection(HOST, PORT, timeout=TIMEOUT)
        conn.request("GET", "/v1/health")
        sessions = json.loads(conn.getresponse().read()).get("sessions")
        conn.request("GET", "/metrics")
        for line in conn.getresponse().read().decode().splitlines():
            if line.startswith("tubeguard_steps_total "):
                steps = int(float(line.split()[1]))
        conn.close()
    except (OSError, ValueError, http.client.HTTPException):
        pass
    return sessions, steps


series = []  # the printed lines: (elapsed, rss, fds, threads, sessions)
fine = []    # (rss, fds, threads) every second, for the verdict: less noise than the lines


def sample(t0):
    p = proc()
    if p is None:
        return False
    sessions, steps = server_counts()
    rss, fds, threads = p
    with lock:
        n, out = done, dict(outcomes)
    series.append((time.monotonic() - t0, rss, fds, threads, sessions))
    bad = " ".join("%s:%d" % (k, v) for k, v in sorted(out.items(), key=lambda kv: str(kv[0])))
    print("%6.0f s  rss %7.1f MiB  fds %4d  threads %3d  sessions %4s  steps %8s  requests %8d"
          "  non-2xx %s" % (series[-1][0], rss, fds, threads, sessions, steps, n, bad or "-"),
          flush=True)
    return True


def quarter_mean(values, q):
    n = len(values)
    part = values[n * q // 4: n * (q + 1) // 4]
    return sum(part) / len(part)


def main():
    t0 = time.monotonic()
    p = proc()
    if p is None:
        print("soak: the server is gone before the start", flush=True)
        return 1
    before_fds = p[1]
    sample(t0)
    threads = [threading.Thread(target=worker, args=(i,), daemon=True) for i in range(WORKERS)]
    for t in threads:
        t.start()
    alive = True
    next_line = t0 + EVERY
    while time.monotonic() - t0 < SECONDS:
        time.sleep(min(1.0, max(0.0, next_line - time.monotonic())))
        reap()
        p = proc()
        if p is not None:
            fine.append(p)
        if time.monotonic() >= next_line:
            next_line += EVERY
            if not sample(t0):
                alive = False
                break
        elif proc() is None:
            alive = False
            break
    stop.set()
    for t in threads:
        t.join(timeout=2 * TIMEOUT)
    reap(force=True)
    if not alive or proc() is None:
        print("soak: THE SERVER DIED after %.0f s" % (time.monotonic() - t0), flush=True)
        return 1
    sample(t0)

    # Once the load is gone: every connection closed, every session deleted.
    deadline = time.monotonic() + 20
    after = proc()
    while after and after[1] > before_fds and time.monotonic() < deadline:
        time.sleep(0.5)
        after = proc()
    if after is None:
        print("soak: THE SERVER DIED after the load", flush=True)
        return 1
    left, _ = server_counts()

    with lock:
        n, out = done, dict(outcomes)
    print("soak: %d requests, non-2xx and transport outcomes: %s" % (
        n, ", ".join("%s %d" % (k, v) for k, v in sorted(out.items(), key=lambda kv: str(kv[0])))
        or "none"))
    reasons = []
    names = ["rss MiB", "fds", "threads", "sessions"]
    for i, name in enumerate(names, start=1):
        vals = [s[i] for s in series if s[i] is not None]
        if not vals:
            continue
        line = "soak: %-8s first %7.1f  last %7.1f  max %7.1f" % (name, vals[0], vals[-1], max(vals))
        if i <= 3 and len(fine) >= 8:
            vals = [f[i - 1] for f in fine]  # the quarters from the per-second readings
            q2, q4 = quarter_mean(vals, 1), quarter_mean(vals, 3)
            line += "  mean of 2nd quarter %7.1f, of last quarter %7.1f" % (q2, q4)
            if name == "rss MiB" and q4 > 1.10 * q2:
                reasons.append("RSS +%.0f%%" % (100 * (q4 / q2 - 1)))
            if name == "fds" and q4 > q2 + 5:
                reasons.append("descriptors +%.1f" % (q4 - q2))
            if name == "threads":
                n4 = max(vals[len(vals) * 3 // 4:])
                n2 = max(vals[len(vals) // 4: len(vals) // 2])
                if n4 > n2:
                    reasons.append("threads %d -> %d" % (n2, n4))
        print(line)
    print("soak: after the load: fds %d (before it: %d), rss %.1f MiB, threads %d, sessions %s"
          % (after[1], before_fds, after[0], after[2], left))
    if after[1] > before_fds + 3:
        reasons.append("descriptors after the load %d, before it %d" % (after[1], before_fds))
    if left not in (0, None):
        reasons.append("%s sessions left after every client deleted its own" % left)
    unexpected = {k: v for k, v in out.items() if isinstance(k, int) and k >= 500 and k != 503}
    if unexpected:
        print("soak: WARNING: server errors %s" % unexpected)
    if len(fine) < 8:
        print("soak: verdict: too short to tell (%d readings)" % len(fine))
        return 0
    if reasons:
        print("soak: verdict: growing (%s)" % "; ".join(reasons))
        return 3
    print("soak: verdict: flat")
    return 0


sys.exit(main())
PY
rc=$?
[[ $rc == 1 ]] && died "the server died during the soak"

# A clean stop after all that.
kill -TERM "$pid"
for _ in $(seq 300); do running "$pid" || break; sleep 0.1; done
running "$pid" && died "the server did not exit within 30 s of SIGTERM"
wait "$pid"
st=$?
pid=""
[[ $st == 0 ]] || died "the server exited with status $st on SIGTERM"
echo "soak: the server exited 0 on SIGTERM"
exit "$rc"
