#!/usr/bin/env bash
# Polydisperse input to `enduring dem` (Particles/Radius distribution, Radius spread):
# 1. bad size input: in bad_input.sh, with the other keys;
# 2. a random polydisperse packing runs: the snapshot's radii lie in the distribution's range,
#    masses are r^3 (constant density, m = 1 at R = 1), moments of inertia are not written but
#    the volume fraction of the actual spheres is theta_p;
# 3. equal spheres named through a distribution with spread 0 give the very run of the default
#    (every dataset identical);
# 4. a branch (Preparation = state) from the polydisperse state with the default radius keys is
#    refused (the time step rule would miss its small spheres); with the sizes it was made with
#    it runs.
set -u
enduring=$1
src=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail=0
# 2. A polydisperse run that also writes a state for 4.
cat > poly.prm <<'PRM'
subsection Particles
  set Preparation = random
  set Number = 300
  set Volume fraction = 0.55
  set Radius distribution = uniform
  set Radius spread = 0.4
end
subsection Schedule
  set Segments = steady(rate=0.1, duration=0.1)
end
subsection Output
  set Sample interval = 0.01
  set Snapshot times = 0
  set State times = 0.05
  set VTU = false
end
PRM
"$enduring" dem poly.prm -o poly.h5 --quiet || { echo "FAIL polydisperse run"; fail=1; }
/usr/bin/python3 - poly.h5 <<'PY' || fail=1
import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], "r")
s = f["/snapshots/0000"]
r, m = s["radius"][()], s["mass"][()]
box = f["/constants"].attrs["box_length"]
bad = 0
if len(r) != 300 or r.min() < 0.6 or r.max() > 1.4 or r.std() < 0.1:
    print("FAIL radii:", len(r), r.min(), r.max(), r.std()); bad = 1
if np.max(np.abs(m / r**3 - 1.0)) > 1e-14:
    print("FAIL masses are not r^3:", np.max(np.abs(m / r**3 - 1.0))); bad = 1
phi = (4.0 / 3.0 * np.pi * r**3).sum() / np.prod(box)
if abs(phi - 0.55) > 1e-12:
    print("FAIL volume fraction of the actual spheres:", phi); bad = 1
if not bad:
    print("ok   polydisperse run: radii %.3f..%.3f, phi %.15f" % (r.min(), r.max(), phi))
sys.exit(bad)
PY

# 3. Spread 0 through a distribution is the default run, bit for bit.
sed 's/duration=0.3); stop(duration=0.05)/duration=0.1)/; s/Snapshot times = 0.3/Snapshot times = 0.1/; s/VTU = true/VTU = false/' \
  "$src/small_case.prm" > mono.prm
sed 's/  set Seed = 1/  set Seed = 1\n  set Radius distribution = lognormal\n  set Radius spread = 0/' \
  mono.prm > mono0.prm
"$enduring" dem mono.prm -o a.h5 --quiet || { echo "FAIL run mono.prm"; fail=1; }
"$enduring" dem mono0.prm -o b.h5 --quiet || { echo "FAIL run mono0.prm (spread 0 through a distribution)"; fail=1; }
[[ -e a.h5 && -e b.h5 ]] && /usr/bin/python3 - a.h5 b.h5 <<'PY' || fail=1
import sys, h5py, numpy as np
a, b = (h5py.File(x, "r") for x in sys.argv[1:])
names = []
a.visit(lambda n: names.append(n) if isinstance(a[n], h5py.Dataset) else None)
bad = [n for n in names if n not in b or not np.array_equal(a[n][()], b[n][()], equal_nan=True)]
print(("FAIL differs: %s" % bad) if bad else "ok   spread 0: %d datasets identical" % len(names))
sys.exit(1 if bad else 0)
PY

# 4. Branching from the polydisperse state.
cat > branch.prm <<'PRM'
subsection Particles
  set Preparation = state
  set State file = poly.state0.h5
end
subsection Schedule
  set Segments = steady(rate=0.1, duration=0.02)
end
subsection Output
  set Sample interval = 0.01
  set VTU = false
end
PRM
"$enduring" dem branch.prm -o branch.h5 --quiet 2> stderr.txt; rc=$?
if [[ $rc -ne 2 ]] || [[ $(wc -l < stderr.txt) -ne 1 ]] || ! grep -q "'Particles/Radius' = '1': the state has a sphere of radius 0." stderr.txt; then
  echo "FAIL branch with equal-sphere keys: rc=$rc: $(cat stderr.txt)"; fail=1
else
  echo "ok   branch with equal-sphere keys: $(cat stderr.txt)"
fi
sed 's/  set State file = poly.state0.h5/  set State file = poly.state0.h5\n  set Radius distribution = uniform\n  set Radius spread = 0.4/' \
  branch.prm > branch_sized.prm
"$enduring" dem branch_sized.prm -o branch.h5 --quiet || { echo "FAIL branch with the sizes"; fail=1; }
exit $fail
