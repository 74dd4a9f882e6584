#!/usr/bin/env bash
# Checkpoint/restart: a run stopped part-way (by the test hook, and by a real SIGTERM) and
# continued with --restart ends bit-identical to an uninterrupted run; a leftover checkpoint
# without --restart is refused (exit 2) and nothing is overwritten.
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

# A real SIGTERM in a longer run, then --restart.
sed 's/duration=0.3); stop(duration=0.05)/duration=3)/; s/Snapshot times = 0.3/Snapshot times = 1/' \
  "$src/small_case.prm" > long.prm
"$enduring" dem long.prm -o c.h5 --quiet &
pid=$!
# SIGTERM once the run is under way (its handler is installed when the run file exists: on a
# loaded machine MPI start-up alone can take longer than a fixed sleep).
for _ in $(seq 600); do [[ -e c.h5.part ]] && break; sleep 0.1; done
sleep 0.5
kill -TERM $pid
wait $pid
rc=$?
if [[ $rc -eq 143 ]]; then
  [[ -e c.h5.ckpt ]] || { echo "FAIL no checkpoint after SIGTERM"; fail=1; }
  "$enduring" dem long.prm -o c.h5 --quiet --restart || { echo "FAIL restart after SIGTERM"; fail=1; }
  "$enduring" dem long.prm -o d.h5 --quiet || fail=1
  pairs="a.h5:b.h5 d.h5:c.h5"
else
  echo "note: the long run finished (rc=$rc) before SIGTERM; only the hook restart is compared"
  pairs="a.h5:b.h5"
fi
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
sys.exit(bad)
PY
exit $fail
