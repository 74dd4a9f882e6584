#!/usr/bin/env bash
# A 2-rank ensemble equals the merge of two 1-rank runs with the replicas' seeds, bit for bit;
# and a completed run leaves no .part file and a readable run file with the documented groups.
set -eu
enduring=$1
mpiexec=$2
src=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
$mpiexec -n 2 "$enduring" dem "$src/small_case.prm" -o ens.h5 --quiet
sed 's/set Seed = 1/set Seed = 1000004/' "$src/small_case.prm" > seed2.prm
"$enduring" dem "$src/small_case.prm" -o a.h5 --quiet
"$enduring" dem seed2.prm -o b.h5 --quiet
"$enduring" dem --merge m.h5 a.h5 b.h5
[[ ! -e ens.h5.part && ! -e m.h5.part ]]
/usr/bin/python3 - <<'PY'
import h5py, numpy as np, sys
e, m = h5py.File("ens.h5"), h5py.File("m.h5")
bad = 0
for g in ["series", "series_sem", "stress", "stress_sem"]:
    for k in m[g]:
        if not np.array_equal(e[g][k][()], m[g][k][()]):
            print("differs:", g, k); bad = 1
# the replicas differ (own seeds): the standard errors are not all zero
if not np.any(m["series_sem/pressure"][()] > 0):
    print("replicas are identical: seeds were not distinct"); bad = 1
a = h5py.File("a.h5")
for path in ["parameters", "constants", "stress/contact", "series/work", "snapshots/0000/contact_birth_time"]:
    if path not in a:
        print("missing", path); bad = 1
print("ensemble check", "FAILED" if bad else "passed", "over", len(m["series/time"]), "samples")
sys.exit(bad)
PY
