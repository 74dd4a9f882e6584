#!/usr/bin/env bash
# Issue #4: the age-resolved stress spectrum sums to the contact stress the force loop
# accumulates (the run file's /stress/contact) and to a brute-force recomputation from the
# snapshots' contact lists, sum f (x) branch / V, to round-off. The statistics sample at the
# three snapshot times 2, 2.01 and 2.02 (their window), so the spectrum is the mean of three.
# Issue #7 case 08: the run file's normal-dashpot part of the contact stress
# (series/sigma_contact_dashpot) equals the snapshots' sum -fn_dashpot n (x) branch / V and the
# spectrum's S_dashpot summed over ages (the smoke suite tests the dashpots' viscous sign).
set -eu
enduring=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
cat > s.prm <<'PRM'
subsection Particles
  set Number = 256
  set Volume fraction = 0.6
  set Seed = 1
end
subsection Schedule
  set Segments = steady(rate=0.1, duration=2.02)
end
subsection Age statistics
  set Window start = 2
  set Window end = 2.02
  set Sampling interval = 0.01
  set Blocks = 1
end
subsection Numerics
  set Time step = 1e-4
end
subsection Output
  set Sample interval = 0.01
  set Snapshot times = 2, 2.01, 2.02
  set VTU = false
end
PRM
"$enduring" dem s.prm -o s.h5 --quiet
/usr/bin/python3 - <<'PY'
import h5py, numpy as np, sys
f = h5py.File("s.h5", "r")
V = f["constants"].attrs["volume"]
ts = f["stress/time"][()]
brute, loop, dash_brute, dash_series = [], [], [], []
sd = f["series/sigma_contact_dashpot"][()]
assert sd.shape == (len(ts), 3, 3), sd.shape
for k in ["0000", "0001", "0002"]:
    g = f["snapshots/" + k]
    brute.append(np.einsum("ni,nj->ij", g["contact_force"][()], g["contact_branch"][()]) / V)
    j = int(np.argmin(abs(ts - g.attrs["time"])))
    assert abs(ts[j] - g.attrs["time"]) < 1e-12
    loop.append(f["stress/contact"][()][j])
    b = g["contact_branch"][()]
    n = b / np.linalg.norm(b, axis=1)[:, None]
    dash_brute.append(np.einsum("ni,nj->ij", -g["contact_fn_dashpot"][()][:, None] * n, b) / V)
    dash_series.append(sd[j])
    assert len(g["contact_force"]) > 100, "too few contacts for a meaningful check"
g = f["age_statistics"]
assert g.attrs["sample_instants"] == 3
spectrum = g["spectrum/S"][()].reshape(-1, 3, 3).sum(axis=0)
spectrum_dashpot = g["spectrum/S_dashpot"][()].reshape(-1, 3, 3).sum(axis=0)
scale = np.max(abs(spectrum))
errors = {
    "snapshot vs force loop": max(np.max(abs(b - l)) for b, l in zip(brute, loop)) / scale,
    "spectrum vs snapshots": np.max(abs(spectrum - sum(brute) / 3)) / scale,
    "spectrum vs force loop": np.max(abs(spectrum - sum(loop) / 3)) / scale,
    "dashpot series vs snapshots": max(np.max(abs(b - l)) for b, l in zip(dash_brute, dash_series)) / scale,
    "dashpot series vs spectrum": np.max(abs(spectrum_dashpot - sum(dash_series) / 3)) / scale,
}
for k, v in errors.items():
    print(k, "relative difference", v)
sys.exit(0 if all(v < 1e-12 for v in errors.values()) else 1)
PY
