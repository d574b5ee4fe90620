#!/usr/bin/env bash
# `tubeguard model`: the report of a built-in model and of a file, as text and as JSON, and the
# exit status 2 with the message for a bad document, setpoint or option.
set -u
bin=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
passed=0

check() {  # check NAME EXPECTED_STATUS ACTUAL_STATUS FILE PATTERN
  local name=$1 want=$2 got=$3
  if [ "$got" != "$want" ]; then
    echo "FAIL $name: exit status $got, expected $want"
    sed 's/^/    /' "$4"
    failures=$((failures + 1))
  elif ! grep -qF -- "$5" "$4"; then
    echo "FAIL $name: output lacks '$5'; it was:"
    sed 's/^/    /' "$4"
    failures=$((failures + 1))
  else
    passed=$((passed + 1))
  fi
}

"$bin" model quadruple_tank >"$work/out" 2>&1
check text 0 $? "$work/out" "equilibrium at h1 = 0.6, h2 = 0.6: found in"
check text-ranks 0 0 "$work/out" "controllability [B AB ..]: rank 4 of 4"
check text-observable 0 0 "$work/out" "observability [C; CA; ..]: rank 4 of 4"
check text-stable 0 0 "$work/out" "stable (every |lambda| < 1)"
check text-derivatives 0 0 "$work/out" "first order (Jacobian): worst relative error"

"$bin" model coupled_tanks --setpoint 0.5,0.5 --json >"$work/out" 2>&1
check json 0 $? "$work/out" '"converged": true'
python3 - "$work/out" <<'PY' || { echo "FAIL json-members"; failures=$((failures + 1)); }
import json, sys
r = json.load(open(sys.argv[1]))
assert r["setpoint"] == {"h1": 0.5, "h2": 0.5}, r["setpoint"]
assert r["states"] == ["h1", "h2"] and r["inputs"] == ["u"]
assert r["controllability"]["rank"] == 2 and r["observability"]["rank"] == 2
assert r["derivatives"]["first"]["worst"]["error"] < 1e-9
assert len(r["linearisation"]["A"]) == 2
PY

cat >"$work/m.json" <<'JSON'
{"name": "leaky", "states": [{"name": "h", "x0": 0.2}], "inputs": [{"name": "q", "bounds": [0, 1]}],
 "outputs": [{"name": "y", "expr": "h", "setpoint": 0.5}],
 "dynamics": {"ode": ["-0.2*h + q"]}, "dt": 0.1}
JSON
"$bin" model "$work/m.json" >"$work/out" 2>&1
check file 0 $? "$work/out" "inputs: q = 0.1"
"$bin" model - <"$work/m.json" >"$work/out" 2>&1
check stdin 0 $? "$work/out" "model leaky: 1 state, 1 input, 1 output"

# A computed output: its row of the Jacobian is named by the output. exp(10 h) bends the most, so
# its central differences are the least exact: the worst entry is its.
cat >"$work/computed.json" <<'JSON'
{"name": "leaky", "states": [{"name": "h", "x0": 0.2}], "inputs": [{"name": "q", "bounds": [0, 1]}],
 "outputs": [{"name": "y", "expr": "h", "setpoint": 0.5}, {"name": "e", "expr": "exp(10*h)"}],
 "dynamics": {"ode": ["-0.2*h + q"]}, "dt": 0.1}
JSON
"$bin" model "$work/computed.json" >"$work/out" 2>&1
check computed-output 0 $? "$work/out" "first order (Jacobian): worst relative error"
check computed-output-named 0 0 "$work/out" "(d e / d h at "
check computed-output-count 0 0 "$work/out" "24 entries compared"

sed 's/-0.2\*h/-sqr(h)/' "$work/m.json" >"$work/bad.json"
"$bin" model "$work/bad.json" >"$work/out" 2>&1
check bad-document 2 $? "$work/out" "dynamics.ode[0]: at 2: unknown function 'sqr'"
"$bin" model coupled_tanks --setpoint 0.5 >"$work/out" 2>&1
check setpoint-length 2 $? "$work/out" "--setpoint: must have 2 values (one per output), not 1"
"$bin" model coupled_tanks --setpoint 0.5,x >"$work/out" 2>&1
check setpoint-number 2 $? "$work/out" "--setpoint needs numbers separated by commas"
"$bin" model no_such_model >"$work/out" 2>&1
check unknown-model 2 $? "$work/out" "no built-in model 'no_such_model'"
"$bin" model "$work/missing.json" >"$work/out" 2>&1
check missing-file 2 $? "$work/out" "cannot open"
"$bin" model >"$work/out" 2>&1
check no-file 2 $? "$work/out" "no model file given"
"$bin" model coupled_tanks --bogus >"$work/out" 2>&1
check unknown-option 2 $? "$work/out" "unknown option --bogus"

echo "model_test: $passed passed, $failures failed"
[ "$failures" -eq 0 ]
