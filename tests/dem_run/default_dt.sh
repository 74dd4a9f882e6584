#!/usr/bin/env bash
# The default time step (Numerics/Time step = 0): dt = min(t_c/50, T/200), t_c = pi/omega_d of
# the stiffest expected contact (m_eff = m/2; linear: k = K_n/R; Hertz: k = dF/dDelta =
# 1.5 K_n (Delta/R)^{1/2}/R at Delta/R = Contact/Expected max overlap), T the shortest
# oscillation period of the schedule. The chosen dt is read from the run file's /constants@dt
# and compared with the closed form to 1e-12 relative (the same formula evaluated in Python: a
# few ulps), and for the paper's defaults with the issue's t_c = 4.970e-3 to its printed
# precision (+-0.0005e-3, i.e. 1e-4 relative).
set -u
enduring=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
fail=0
run() { # name, contact body, schedule
  cat > "$1.prm" <<PRM
subsection Particles
  set Number = 256
end
subsection Contact
$2
end
subsection Schedule
  set Segments = $3
end
subsection Age statistics
  set Enabled = false
end
subsection Output
  set VTU = false
end
PRM
  "$enduring" dem "$1.prm" -o "$1.h5" --quiet 2> "$1.err" || { echo "FAIL run $1: $(cat "$1.err")"; fail=1; }
}
run linear "" "steady(rate=0.1, duration=0.01)"
run hertz $'  set Normal model = hertz\n  set Expected max overlap = 0.05' "steady(rate=0.1, duration=0.01)"
run hertz_default_overlap "  set Normal model = hertz" "steady(rate=0.1, duration=0.01)"
# Two oscillations, the shorter period T = 0.01 gives T/200 = 5e-5 < t_c/50 = 9.94e-5.
run oscillation "" "oscillate(amplitude=0.1, period=0.02, cycles=1); oscillate(amplitude=0.1, period=0.01, cycles=1)"
# A slow oscillation (T/200 = 5e-3): t_c/50 is the smaller.
run slow_oscillation "" "oscillate(amplitude=0.1, period=1, cycles=0.02)"
[[ $fail -eq 0 ]] || exit 1
/usr/bin/python3 - <<'PY'
import h5py, math, sys
m_eff, R = 0.5, 1.0  # two unit spheres of mass 1 (density 0: the paper's units)
def tc(k, damping):
    return math.pi / math.sqrt(k / m_eff - (damping / (2 * m_eff)) ** 2)
def hertz_k(kn, overlap):
    return 1.5 * kn * math.sqrt(overlap) / R
t_lin = tc(2e5 / R, 20.04)
expected = {
    "linear": t_lin / 50,
    "hertz": tc(hertz_k(2e5, 0.05), 20.04) / 50,
    "hertz_default_overlap": tc(hertz_k(2e5, 0.02), 20.04) / 50,
    "oscillation": min(t_lin / 50, 0.01 / 200),
    "slow_oscillation": min(t_lin / 50, 1.0 / 200),
}
bad = 0
for name, want in expected.items():
    dt = h5py.File(name + ".h5", "r")["constants"].attrs["dt"]
    ok = abs(dt - want) <= 1e-12 * want
    print(("ok  " if ok else "FAIL"), name, "dt =", repr(dt), "closed form", repr(want))
    bad |= not ok
# The issue's number for the paper's defaults (linear, K_n = 2e5, R_e = 20.04, m = R = 1).
dt = h5py.File("linear.h5", "r")["constants"].attrs["dt"]
ok = abs(dt - 4.970e-3 / 50) <= 0.0005e-3 / 50
print(("ok  " if ok else "FAIL"), "linear dt x 50 =", dt * 50, "(issue: 4.970e-3)")
bad |= not ok
# The oscillation case is set by T/200, the slow one by t_c/50.
osc = h5py.File("oscillation.h5", "r")["constants"].attrs["dt"]
slow = h5py.File("slow_oscillation.h5", "r")["constants"].attrs["dt"]
ok = osc < t_lin / 50 and slow == dt
print(("ok  " if ok else "FAIL"), "oscillation dt", osc, "< t_c/50; slow oscillation dt", slow, "= linear dt")
bad |= not ok
sys.exit(1 if bad else 0)
PY
