#!/usr/bin/env bash
# Checkpoint/restart: a run stopped part-way (by the test hook, by a real SIGTERM and by a
# SIGINT) and continued with --restart ends bit-identical to an uninterrupted run; a leftover
# checkpoint without --restart is refused (exit 2) and nothing is overwritten.
set -u
enduring=$1
src=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail=0
"$enduring" dem "$src/small_case.prm" -o a.h5 --quiet || fail=1
"$enduring" dem "$src/small_case.prm" -o b.h5 --quiet --stop-after-steps 1500 2>log.txt
rc=$?
[[ $rc -eq 143 && -e b.h5.ckpt && -e b.h5.part && ! -e b.h5 ]] || { echo "FAIL stop: rc=$rc"; cat log.txt; fail=1; }
"$enduring" dem "$src/small_case.prm" -o b.h5 --quiet 2>log.txt
rc=$?
[[ $rc -eq 2 && $(wc -l < log.txt) -eq 1 ]] || { echo "FAIL refusal: rc=$rc"; cat log.txt; fail=1; }
"$enduring" dem "$src/small_case.prm" -o b.h5 --quiet --restart || { echo "FAIL restart"; fail=1; }
[[ -e b.h5 && ! -e b.h5.ckpt && ! -e b.h5.part ]] || { echo "FAIL files after restart"; fail=1; }

# A real SIGTERM, and a SIGINT (Ctrl-C), which must behave the same: in a longer run each
# writes the checkpoint and the readable FILE.part, says so in one line on stderr and exits
# with 128 + the signal (143, 130); --restart then completes the run (no checkpoint or .part
# left) bit-identical to an uninterrupted one. The run must be interrupted part-way (t = 5 is
# about 0.7 s of stepping here): should it finish before the signal, a longer one is tried; the
# test fails if none could be interrupted (it used to skip the comparison then).
pairs="a.h5:b.h5"
for signal in TERM INT; do
  number=$(kill -l $signal)
  interrupted=0
  for duration in 5 20; do
    sed "s/duration=0.3); stop(duration=0.05)/duration=$duration)/; s/Snapshot times = 0.3/Snapshot times = 1/" \
      "$src/small_case.prm" > long$duration.prm
    rm -f $signal.h5 $signal.h5.part $signal.h5.ckpt
    "$enduring" dem long$duration.prm -o $signal.h5 --quiet 2> log.txt &
    pid=$!
    # The handlers are installed once the run file exists, a few milliseconds later (on a loaded
    # machine MPI start-up alone can take longer than a fixed sleep); a SIGINT before that is
    # ignored (a background job of a script ignores SIGINT) and the run completes.
    for _ in $(seq 600); do [[ -e $signal.h5.part ]] && break; sleep 0.1; done
    sleep 0.2
    kill -$signal $pid
    wait $pid
    rc=$?
    if [[ $rc -ne 0 ]]; then interrupted=1; break; fi
    echo "note: the run of duration $duration finished before SIG$signal; trying a longer one"
  done
  if [[ $interrupted -ne 1 ]]; then echo "FAIL: no run could be interrupted by SIG$signal"; fail=1; continue; fi
  [[ $rc -eq $((128 + number)) ]] || { echo "FAIL SIG$signal: exit code $rc, expected $((128 + number))"; fail=1; }
  [[ -e $signal.h5.ckpt && -e $signal.h5.part && ! -e $signal.h5 ]] || { echo "FAIL SIG$signal: files $(ls)"; fail=1; }
  if [[ $(wc -l < log.txt) -ne 1 ]] || ! grep -q "stopped by signal $number .*checkpoint $signal.h5.ckpt written" log.txt; then
    echo "FAIL SIG$signal: stderr:"; cat log.txt; fail=1
  fi
  echo "SIG$signal: $(cat log.txt)"
  "$enduring" dem long$duration.prm -o $signal.h5 --quiet --restart || { echo "FAIL restart after SIG$signal"; fail=1; }
  [[ -e $signal.h5 && ! -e $signal.h5.ckpt && ! -e $signal.h5.part ]] || { echo "FAIL SIG$signal: files after restart $(ls)"; fail=1; }
  [[ -e d$duration.h5 ]] || "$enduring" dem long$duration.prm -o d$duration.h5 --quiet || fail=1
  pairs="$pairs d$duration.h5:$signal.h5"
done
/usr/bin/python3 - $pairs <<'PY' || fail=1
import sys, h5py, numpy as np
bad = 0
for pair in sys.argv[1:]:
    a, b = (h5py.File(x, "r") for x in pair.split(":"))
    names = []
    a.visit(lambda n: names.append(n) if isinstance(a[n], h5py.Dataset) else None)
    for n in names:
        if n not in b or not np.array_equal(a[n][()], b[n][()], equal_nan=True):
            print("differs:", pair, n); bad = 1
    print(pair, "compared", len(names), "datasets:", "identical" if not bad else "DIFFERENT")
    bad |= len(names) < 20
sys.exit(bad)
PY
exit $fail
