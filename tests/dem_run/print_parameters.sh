#!/usr/bin/env bash
# `enduring dem --print-parameters` prints every entry with its default (exit 0, nothing on
# stderr); the printed file fed back as the case file runs with the same resolved parameters
# (/parameters@resolved) and derived constants (/constants) as an empty case file, i.e. the
# defaults. Both runs are stopped by the test hook after the first sample interval (the defaults
# are 4000 spheres for t = 10): exit 128 + SIGTERM with a readable FILE.part.
set -u
enduring=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail=0
"$enduring" dem --print-parameters > defaults.prm 2> err.txt
rc=$?
[[ $rc -eq 0 && ! -s err.txt && -s defaults.prm ]] || { echo "FAIL print: rc=$rc $(cat err.txt)"; fail=1; }
for section in Particles Contact Numerics Schedule "Age statistics" Barostat "Negative control" Output; do
  grep -q "^subsection $section\$" defaults.prm || { echo "FAIL: no subsection $section"; fail=1; }
done
: > empty.prm
for case in defaults empty; do
  "$enduring" dem $case.prm -o $case.h5 --quiet --stop-after-steps 1 2> $case.err
  rc=$?
  [[ $rc -eq 143 && -e $case.h5.part ]] || { echo "FAIL run $case.prm: rc=$rc $(cat $case.err)"; fail=1; }
done
[[ $fail -eq 0 ]] || exit 1
/usr/bin/python3 - <<'PY'
import h5py, re, sys

def settings(text):
    """{subsection path/key: value} of a .prm text (comments dropped)."""
    out, stack = {}, []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if line.startswith("subsection "):
            stack.append(line[len("subsection "):].strip())
        elif line == "end":
            stack.pop()
        elif line.startswith("set "):
            key, value = line[4:].split("=", 1)
            out["/".join(stack + [key.strip()])] = value.strip()
    return out

bad = 0
a, b = h5py.File("defaults.h5.part", "r"), h5py.File("empty.h5.part", "r")
ra, rb = a["parameters"].attrs["resolved"], b["parameters"].attrs["resolved"]
ra = ra.decode() if isinstance(ra, bytes) else ra
rb = rb.decode() if isinstance(rb, bytes) else rb
if ra != rb:
    print("FAIL: resolved parameters differ"); bad = 1
for k in b["constants"].attrs:
    va, vb = a["constants"].attrs[k], b["constants"].attrs[k]
    if str(va) != str(vb):
        print("FAIL: constants", k, va, vb); bad = 1
printed = settings(open("defaults.prm").read())
resolved = settings(rb)
if printed != resolved:
    for k in sorted(set(printed) | set(resolved)):
        if printed.get(k) != resolved.get(k):
            print("FAIL: printed", k, repr(printed.get(k)), "resolved", repr(resolved.get(k)))
    bad = 1
# A few documented defaults (dem/README.md, dem/run/run_parameters.cpp).
for k, v in {"Particles/Number": "4000", "Contact/Kn": "2e5", "Contact/Damping": "20.04",
             "Numerics/Time step": "0", "Barostat/Enabled": "false",
             "Output/Checkpoint interval": "600"}.items():
    if printed.get(k) != v:
        print("FAIL: default", k, repr(printed.get(k)), "expected", v); bad = 1
print(len(printed), "entries printed;", "identical resolved parameters" if not bad else "MISMATCH")
sys.exit(bad)
PY
