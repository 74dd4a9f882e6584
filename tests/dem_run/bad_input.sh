#!/usr/bin/env bash
# Bad input to `enduring dem`: one line naming key, value and what is allowed; exit code 2;
# an existing output file is left untouched.
set -u
enduring=$1
src=$(dirname "$0")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
echo "finished run" > out.h5
before=$(md5sum out.h5)
fail=0
check() { # name, expected text, prm body
  printf '%s\n' "$3" > bad.prm
  "$enduring" dem bad.prm -o out.h5 > stdout.txt 2> stderr.txt
  rc=$?
  lines=$(wc -l < stderr.txt)
  if [[ $rc -ne 2 ]] || [[ $lines -ne 1 ]] || ! grep -q -- "$2" stderr.txt; then
    echo "FAIL $1: rc=$rc lines=$lines: $(cat stderr.txt)"
    fail=1
  else
    echo "ok   $1: $(cat stderr.txt)"
  fi
  [[ $(md5sum out.h5) == "$before" ]] || { echo "FAIL $1: out.h5 was changed"; fail=1; }
  [[ ! -e out.h5.part ]] || { echo "FAIL $1: out.h5.part was written"; fail=1; }
}
check unknown-key "'Particles/Numbr'" $'subsection Particles\nset Numbr = 3\nend'
check out-of-range "'Particles/Volume fraction' = '0.9'" $'subsection Particles\nset Volume fraction = 0.9\nend'
check fcc-count "'Particles/Number' = '1000'" $'subsection Particles\nset Number = 1000\nend'
check random-fraction "'Particles/Volume fraction' = '0.7'" $'subsection Particles\nset Preparation = random\nset Volume fraction = 0.7\nend'
check dt-too-large "'Numerics/Time step' = '0.001'" $'subsection Numerics\nset Time step = 0.001\nend'
check bad-schedule "Schedule/Segments segment 1" $'subsection Schedule\nset Segments = steady(rate=0.1)\nend'
check missing-end "missing 'end'" $'subsection Particles\nset Number = 256'
# Barostat keys (dem/README.md).
check barostat-enabled "'Barostat/Enabled' = 'maybe'" $'subsection Barostat\nset Enabled = maybe\nend'
check barostat-tensile "'Barostat/Target normal stress' = '5'" $'subsection Barostat\nset Target normal stress = 5\nend'
check barostat-zero "'Barostat/Target normal stress' = '0'" $'subsection Barostat\nset Enabled = true\nset Target normal stress = 0\nend'
check barostat-tau "'Barostat/Relaxation time' = '0'" $'subsection Barostat\nset Relaxation time = 0\nend'
# Size keys (dem/README.md): fcc with a distribution, unknown kind, spreads out of range, a
# spread with mono, a fraction random placement cannot reach.
check fcc-polydisperse "'Particles/Radius distribution' = 'uniform'" \
  $'subsection Particles\nset Number = 256\nset Radius distribution = uniform\nset Radius spread = 0.2\nend'
check unknown-distribution "'Particles/Radius distribution' = 'gamma'" \
  $'subsection Particles\nset Preparation = random\nset Radius distribution = gamma\nend'
check spread-range "'Particles/Radius spread' = '0.95'" \
  $'subsection Particles\nset Preparation = random\nset Radius distribution = uniform\nset Radius spread = 0.95\nend'
check spread-negative "'Particles/Radius spread' = '-0.1'" \
  $'subsection Particles\nset Preparation = random\nset Radius distribution = uniform\nset Radius spread = -0.1\nend'
check lognormal-spread "'Particles/Radius spread' = '0.6'" \
  $'subsection Particles\nset Preparation = random\nset Radius distribution = lognormal\nset Radius spread = 0.6\nend'
check mono-spread "'Particles/Radius spread' = '0.1'" \
  $'subsection Particles\nset Preparation = random\nset Radius spread = 0.1\nend'
check poly-fraction "'Particles/Volume fraction' = '0.65'" \
  $'subsection Particles\nset Preparation = random\nset Radius distribution = lognormal\nset Radius spread = 0.2\nset Volume fraction = 0.65\nend'
# Checkpoint and state keys.
check checkpoint-interval "'Output/Checkpoint interval' = '-1'" $'subsection Output\nset Checkpoint interval = -1\nend'
check state-times "'Output/State times' = '-1'" $'subsection Output\nset State times = -1\nend'
check state-file-missing "'Particles/State file' = 'nope.state0.h5'" $'subsection Particles\nset Preparation = state\nset State file = nope.state0.h5\nend'
check state-file-empty "'Particles/State file' = ''" $'subsection Particles\nset Preparation = state\nend'
# --restart without a checkpoint, and a left-over checkpoint without --restart.
printf 'subsection Particles\nset Number = 256\nend\n' > good.prm
for mode in restart-missing leftover; do
  if [[ $mode == leftover ]]; then echo x > out.h5.ckpt; args=(); want="an unfinished run left the checkpoint"
  else args=(--restart); want="'--restart' = 'out.h5.ckpt'"; fi
  "$enduring" dem good.prm -o out.h5 "${args[@]}" > stdout.txt 2> stderr.txt; rc=$?
  if [[ $rc -ne 2 ]] || [[ $(wc -l < stderr.txt) -ne 1 ]] || ! grep -q -- "$want" stderr.txt; then
    echo "FAIL $mode: rc=$rc: $(cat stderr.txt)"; fail=1
  else echo "ok   $mode: $(cat stderr.txt)"; fi
  rm -f out.h5.ckpt
  [[ $(md5sum out.h5) == "$before" ]] || { echo "FAIL $mode: out.h5 was changed"; fail=1; }
done
# A missing case file: exactly one line on stderr naming it, nothing on stdout, exit code 2, no
# output written.
"$enduring" dem does-not-exist.prm -o out.h5 > stdout.txt 2> stderr.txt; rc=$?
lines=$(wc -l < stderr.txt)
if [[ $rc -ne 2 ]] || [[ $lines -ne 1 ]] || [[ -s stdout.txt ]] || ! grep -q "does-not-exist.prm" stderr.txt; then
  echo "FAIL missing file: rc=$rc lines=$lines: $(cat stderr.txt) $(cat stdout.txt)"; fail=1
else echo "ok   missing file: $(cat stderr.txt)"; fi
[[ ! -e out.h5.part ]] || { echo "FAIL missing file: out.h5.part was written"; fail=1; }
[[ $(md5sum out.h5) == "$before" ]] || { echo "FAIL: out.h5 was changed"; fail=1; }
exit $fail
