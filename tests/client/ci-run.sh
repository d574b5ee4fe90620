#!/usr/bin/env bash
# ci-run.sh - run tubeguard scenarios on a tubeguard server from a CI pipeline.
#
#   ci-run.sh [--server URL] [--token TOKEN] [--out DIR] [--samples] [--keep]
#             [--timeout SECONDS] SCENARIO.json...
#
# Each scenario is POSTed to URL/v1/runs and run to completion. One summary line is printed
# per scenario:
#
#   PASS sensor-ramp-on-tank-1 ok=true first_alarm=51.3 detection_delay=1.3 false_alarms=0
#
# and the result JSON is saved as STEM.result.json next to the scenario, or in DIR with --out.
# --samples also saves the per-step samples as STEM.samples.csv (the same bytes as
# `tubeguard run SCENARIO --samples`). The run's session is deleted afterwards, since sessions
# count against the server's --max-sessions; --keep leaves it for inspection.
#
# The server defaults to $TUBEGUARD_SERVER or http://127.0.0.1:8080, the token to
# $TUBEGUARD_TOKEN (prefer the variable: it is not visible in the process list; the token is
# handed to curl on its standard input, never on its command line).
#
# Exit status: 0 every scenario met its expectations, 1 at least one did not ("ok": false),
# 2 a usage error, an unreachable server or an HTTP error (such as 422 for a bad document).
# Needs bash and curl; uses python3 to read JSON when it is there, plain text matching if not.
set -u

server="${TUBEGUARD_SERVER:-http://127.0.0.1:8080}"
token="${TUBEGUARD_TOKEN:-}"
out_dir=""
want_samples=0
keep=0
timeout=600

usage() {
  [ -n "${1:-}" ] && echo "ci-run.sh: $1" >&2
  echo "usage: ci-run.sh [--server URL] [--token TOKEN] [--out DIR] [--samples] [--keep]" \
       "[--timeout SECONDS] SCENARIO.json..." >&2
  exit 2
}

scenarios=()
while [ $# -gt 0 ]; do
  case "$1" in
    --server) [ $# -ge 2 ] || usage "--server needs a URL"; server="$2"; shift 2 ;;
    --token) [ $# -ge 2 ] || usage "--token needs a value"; token="$2"; shift 2 ;;
    --out) [ $# -ge 2 ] || usage "--out needs a directory"; out_dir="$2"; shift 2 ;;
    --timeout)
      [ $# -ge 2 ] || usage "--timeout needs seconds"
      case "$2" in ''|*[!0-9]*) usage "--timeout needs a whole number of seconds" ;; esac
      timeout="$2"; shift 2 ;;
    --samples) want_samples=1; shift ;;
    --keep) keep=1; shift ;;
    -h|--help) sed -n '2,25p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --) shift; scenarios+=("$@"); break ;;
    -*) usage "unknown option $1" ;;
    *) scenarios+=("$1"); shift ;;
  esac
done
[ ${#scenarios[@]} -gt 0 ] || usage "no scenario given"
command -v curl >/dev/null 2>&1 || { echo "ci-run.sh: curl is required" >&2; exit 2; }
server="${server%/}"
if [ -n "$out_dir" ]; then
  mkdir -p "$out_dir" || { echo "ci-run.sh: cannot create $out_dir" >&2; exit 2; }
fi

have_python=0
command -v python3 >/dev/null 2>&1 && have_python=1

# curl with the token (if any) passed as a config on stdin. Args: curl arguments.
call() {
  if [ -n "$token" ]; then
    printf 'header = "Authorization: Bearer %s"\n' "$token" | curl -K - "$@"
  else
    curl "$@"
  fi
}

# Prints "name<TAB>ok<TAB>first_alarm<TAB>detection_delay<TAB>false_alarms<TAB>session<TAB>samples"
# for a result file, then one "check<TAB>detail" line per failed expectation.
summarize() {
  if [ "$have_python" = 1 ]; then
    python3 - "$1" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
def s(v):
    return "null" if v is None else ("true" if v is True else ("false" if v is False else str(v)))
links = r.get("links") or {}
print("\t".join(s(x) for x in (r.get("name"), r.get("ok"), r.get("first_alarm"),
      r.get("detection_delay"), r.get("false_alarms"), r.get("session", ""),
      links.get("samples", ""))))
for c in r.get("expect") or []:
    if not c.get("ok"):
        print("%s\t%s" % (c.get("check"), c.get("detail", "")))
PY
  else
    # The server writes compact JSON with sorted keys; the top-level "ok" is the last one.
    local text; text="$(tr -d '\n' < "$1")"
    field() { printf '%s' "$text" | sed -n "s/.*\"$1\":\(\"[^\"]*\"\|[^,}]*\).*/\1/p" | tr -d '"'; }
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$(field name)" "$(field ok)" "$(field first_alarm)" \
      "$(field detection_delay)" "$(field false_alarms)" "$(field session)" "$(field samples)"
  fi
}

# The error message of an error response: "path: message".
error_text() {
  if [ "$have_python" = 1 ]; then
    python3 - "$1" <<'PY' 2>/dev/null || head -c 300 "$1"
import json, sys
e = json.load(open(sys.argv[1]))["error"]
print(("%s: " % e["path"] if e.get("path") else "") + e.get("message", "") +
      " (" + e.get("code", "") + ")")
PY
  else
    head -c 300 "$1"
  fi
}

tmp="$(mktemp -d "${TMPDIR:-/tmp}/ci-run.XXXXXX")" || exit 2
trap 'rm -rf "$tmp"' EXIT

status=0
failed=0
for scenario in "${scenarios[@]}"; do
  if [ ! -r "$scenario" ]; then
    echo "ERROR $scenario: cannot read the file" >&2
    status=2
    continue
  fi
  stem="$(basename "$scenario")"
  stem="${stem%.json}"
  dest_dir="${out_dir:-$(dirname "$scenario")}"
  result="$dest_dir/$stem.result.json"

  # "Expect:" turns off curl's 100-continue wait for bodies over 1 KiB.
  code="$(call -sS --max-time "$timeout" -o "$tmp/body" -w '%{http_code}' \
            -H 'Content-Type: application/json' -H 'Expect:' \
            --data-binary "@$scenario" "$server/v1/runs")"
  rc=$?
  if [ $rc -ne 0 ]; then
    echo "ERROR $scenario: cannot reach $server (curl exit $rc)" >&2
    status=2
    continue
  fi
  if [ "$code" != 200 ]; then
    echo "ERROR $scenario: HTTP $code: $(error_text "$tmp/body")" >&2
    status=2
    continue
  fi
  cp "$tmp/body" "$result" || { echo "ERROR $scenario: cannot write $result" >&2; status=2; }

  summary="$(summarize "$tmp/body")"
  IFS=$'\t' read -r name ok first_alarm delay false_alarms session samples <<< "$(printf '%s\n' "$summary" | head -n 1)"
  if [ "$ok" = true ]; then verdict=PASS; else verdict=FAIL; failed=1; fi
  echo "$verdict $name ok=$ok first_alarm=$first_alarm detection_delay=$delay" \
       "false_alarms=$false_alarms"
  printf '%s\n' "$summary" | tail -n +2 | while IFS=$'\t' read -r check detail; do
    [ -n "$check" ] && echo "    failed check $check: $detail"
  done

  if [ "$want_samples" = 1 ] && [ -n "$samples" ]; then
    if ! call -sS -f --max-time "$timeout" -o "$dest_dir/$stem.samples.csv" "$server$samples"; then
      echo "ERROR $scenario: cannot fetch $server$samples" >&2
      status=2
    fi
  fi
  if [ "$keep" = 0 ] && [ -n "$session" ]; then
    call -sS -o /dev/null --max-time 30 -X DELETE "$server/v1/sessions/$session" || true
  fi
done

[ $status -ne 0 ] && exit $status
exit $failed
