#!/usr/bin/env bash
# VTU snapshots (dem/run/vtu.cpp, docs/hdf5.md): the ASCII .vtu written at the snapshot time
# of a dense sheared box (256 spheres at theta_p = 0.65, about 800 contacts of ages 0 to 0.23 at
# t = 0.3, a fifth of them across a periodic face) holds one point per particle with radius, peculiar velocity, spin, the number
# of contacts and the mean contact age, and one line cell per contact with its age and normal
# force, for the contacts whose minimum image is the direct difference of the wrapped positions
# (a contact across a periodic face would be drawn through the box and is left out). Every value
# is compared with the HDF5 snapshot of the same instant (ages = time - contact_birth_time,
# normal force = contact_fn_spring + contact_fn_dashpot) to the 9 significant digits the VTU is
# written with (relative 1e-8), and the .pvd record names the file at its time.
set -u
enduring=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
cat > v.prm <<'PRM'
subsection Particles
  set Number = 256
  set Volume fraction = 0.65
  set Initial velocity = 1
  set Seed = 3
end
subsection Schedule
  set Segments = steady(rate=1, duration=0.3)
end
subsection Age statistics
  set Enabled = false
end
subsection Output
  set Sample interval = 0.05
  set Snapshot times = 0.3
  set VTU = true
end
PRM
"$enduring" dem v.prm -o v.h5 --quiet || { echo "FAIL run"; exit 1; }
[[ -e v_0000.vtu && -e v.pvd && ! -e v_0000.vtu.part ]] || { echo "FAIL: no v_0000.vtu / v.pvd"; ls; exit 1; }
/usr/bin/python3 - <<'PY'
import h5py, numpy as np, sys, xml.etree.ElementTree as ET

bad = 0
def check(ok, what):
    global bad
    print(("ok   " if ok else "FAIL ") + what)
    bad |= not ok

def values(node):
    return np.array(node.text.split(), dtype=float)

f = h5py.File("v.h5", "r")
g = f["snapshots/0000"]
t = g.attrs["time"]
pos = g["position"][()]
n = len(pos)
pairs = g["contact_pairs"][()]
age_h5 = t - g["contact_birth_time"][()]
fn_h5 = g["contact_fn_spring"][()] + g["contact_fn_dashpot"][()]
branch = g["contact_branch"][()]
m = len(pairs)

root = ET.parse("v_0000.vtu").getroot()
piece = root.find("UnstructuredGrid/Piece")
time_vtu = values(root.find("UnstructuredGrid/FieldData/DataArray"))
check(abs(time_vtu[0] - t) <= 1e-8 * t, f"TIME {time_vtu[0]} = snapshot time {t}")
point = {d.get("Name"): d for d in piece.find("PointData")}
cell = {d.get("Name"): d for d in piece.find("CellData")}
check(int(piece.get("NumberOfPoints")) == n, f"{n} points, one per particle")
for name, comps in [("radius", 1), ("peculiar_velocity", 3), ("spin", 3), ("mean_contact_age", 1),
                    ("contacts", 1)]:
    check(name in point and values(point[name]).size == comps * n, f"point field {name}: {comps} x {n}")
conn = values(piece.find("Cells/DataArray[@Name='connectivity']")).astype(np.int64).reshape(-1, 2)
cells = len(conn)
check(int(piece.get("NumberOfCells")) == cells, f"{cells} cells")
for name in ["contact_age", "normal_force"]:
    check(name in cell and values(cell[name]).size == cells, f"cell field {name}: one per cell")
if bad:
    sys.exit(1)

# Which contacts are drawn: those whose branch is the direct difference of the positions.
direct = np.linalg.norm(branch - (pos[pairs[:, 1]] - pos[pairs[:, 0]]), axis=1) < 1e-9
index = {(int(i), int(j)): k for k, (i, j) in enumerate(pairs)}
drawn = [index.get((int(i), int(j)), -1) for i, j in conn]
check(-1 not in drawn, "every cell is a contact of the HDF5 snapshot")
check(sorted(drawn) == sorted(np.flatnonzero(direct).tolist()),
      f"cells = the {direct.sum()} contacts not across a periodic face (of {m}; {m - direct.sum()} across)")
drawn = np.array(drawn)
check(m > 100 and direct.sum() > 50, f"enough contacts to compare ({m})")

def close(a, b):
    return np.all(np.abs(a - b) <= 1e-8 * np.abs(b) + 1e-300)

age_vtu = values(cell["contact_age"])
check(close(age_vtu, age_h5[drawn]), f"contact_age = time - birth time per cell "
      f"(max |diff| {np.max(np.abs(age_vtu - age_h5[drawn])):.2e}, ages {age_h5.min():.4g} .. {age_h5.max():.4g})")
check(np.ptp(age_h5) > 0.05, "the ages differ from contact to contact")
check(close(values(cell["normal_force"]), fn_h5[drawn]), "normal_force = fn_spring + fn_dashpot per cell")
# Per particle, over all its contacts (also those across a face).
degree = np.bincount(pairs.ravel(), minlength=n)
age_sum = np.bincount(pairs[:, 0], weights=age_h5, minlength=n) + \
          np.bincount(pairs[:, 1], weights=age_h5, minlength=n)
mean_age = np.where(degree > 0, age_sum / np.maximum(degree, 1), 0.0)
check(np.array_equal(values(point["contacts"]).astype(int), degree), "contacts per particle")
check(close(values(point["mean_contact_age"]), mean_age), "mean_contact_age per particle")
check(close(values(point["radius"]), g["radius"][()]), "radius")
check(close(values(point["peculiar_velocity"]).reshape(-1, 3), g["velocity"][()]), "peculiar_velocity")
check(close(values(point["spin"]).reshape(-1, 3), g["spin"][()]), "spin")
check(close(values(piece.find("Points/DataArray")).reshape(-1, 3), pos), "points = positions")
ds = ET.parse("v.pvd").getroot().findall("Collection/DataSet")
check(len(ds) == 1 and ds[0].get("file") == "v_0000.vtu" and abs(float(ds[0].get("timestep")) - t) < 1e-9,
      "v.pvd names v_0000.vtu at the snapshot time")
sys.exit(1 if bad else 0)
PY
