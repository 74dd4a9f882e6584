#!/usr/bin/env bash
# Branch states: a run that writes its state at t = 1.5 and a run branched from that state
# (Preparation = state) must continue the same trajectory: the branch's stress series over
# [0, 0.15] equals the original's over [1.5, 1.65] to 1e-6 (the strain is initial strain +
# integral instead of one integral, a rounding difference the chaotic dynamics amplify: 2e-10
# was measured; a lost spring, a reset age or a wrong offset gives 1e-3 or more), and the
# contacts keep their ages (the branch's contact ages at t = 0 are the original's at 1.5).
# Bad state input stops with exit 2 and one line.
set -u
enduring=$1
src=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail=0
# dt = 1e-4 so that samples, the state and the branch's samples fall on one step grid.
sed 's/duration=0.3)/duration=1.6)/; s/Snapshot times = 0.3/Snapshot times = 1.5\n  set State times = 1.5/;
     s/VTU = true/VTU = false/' \
  "$src/small_case.prm" > a.prm
printf 'subsection Numerics\n  set Time step = 1e-4\nend\n' >> a.prm
"$enduring" dem a.prm -o a.h5 --quiet || fail=1
[[ -e a.state0.h5 ]] || { echo "FAIL no state file a.state0.h5"; fail=1; }
cat > b.prm <<'PRM'
subsection Particles
  set Preparation = state
  set State file = a.state0.h5
end
subsection Schedule
  set Segments = steady(rate=0.1, duration=0.1); stop(duration=0.05)
end
subsection Output
  set Sample interval = 0.01
  set Snapshot times = 0
  set VTU = false
end
subsection Numerics
  set Time step = 1e-4
end
PRM
"$enduring" dem b.prm -o b.h5 --quiet || fail=1
/usr/bin/python3 - <<'PY' || fail=1
import h5py, numpy as np, sys
a, b = h5py.File("a.h5", "r"), h5py.File("b.h5", "r")
ta, tb = a["stress/time"][()], b["stress/time"][()]
t0 = h5py.File("a.state0.h5", "r").attrs["state_time"]
assert abs(t0 - 1.5) < 1e-9, t0
bad = 0
for part in ["contact", "kinetic"]:
    sa, sb = a["stress/" + part][()], b["stress/" + part][()]
    worst = 0.0
    for i, t in enumerate(tb):
        j = int(np.argmin(abs(ta - (t + t0))))
        assert abs(ta[j] - t - t0) < 1e-9, (t, ta[j])
        worst = max(worst, np.max(abs(sa[j] - sb[i])) / np.max(abs(sa[j])))
    print(part, "stress: largest relative difference", worst, "over", len(tb), "samples")
    if not worst < 1e-6:
        bad = 1
# Ages kept: mean age of the contacts in the snapshot at the branch point.
ga, gb = a["snapshots/0000"], b["snapshots/0000"]
age_a = ga.attrs["time"] - ga["contact_birth_time"][()]
age_b = gb.attrs["time"] - gb["contact_birth_time"][()]
print("contacts at the branch:", len(age_a), len(age_b), "mean age", age_a.mean(), age_b.mean())
if len(age_a) < 100 or len(age_a) != len(age_b) or not abs(age_a.mean() - age_b.mean()) < 1e-9:
    bad = 1
sys.exit(bad)
PY
# Bad input: a missing state file, a state of another contact model, a run file as a state.
for case in "missing.h5:" "a.state0.h5:Friction" "a.h5:"; do
  file=${case%%:*}
  sed "s/State file = a.state0.h5/State file = $file/" b.prm > c.prm
  if [[ -n ${case#*:} ]]; then
    printf 'subsection Contact\n  set Friction = 0.5\nend\n' >> c.prm
  fi
  "$enduring" dem c.prm -o c.h5 --quiet 2>log.txt
  rc=$?
  if [[ $rc -ne 2 || $(wc -l < log.txt) -ne 1 ]] || ! grep -q "Particles/State file" log.txt || [[ -e c.h5 || -e c.h5.part ]]; then
    echo "FAIL bad state input $case: rc=$rc"; cat log.txt; fail=1
  fi
done
exit $fail
