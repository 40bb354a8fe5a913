#!/usr/bin/env python3
"""`formation-bag export` of a bag against the in-process run's CSV (issue 23, "bags
equal the run"): every row; bit for bit (as text) every column the messages carry as the
same f64 (t, x, y, z, ν, U, inputs, flags, topology, delay, formation error); θ, ψ to
1e-12 rad (the odometry carries a quaternion: quaternion → Euler), η̇ and η̈ to 1e-12
relative (recomputed from θ, ψ and ν with the vehicle model). The same bounds as
nodes/tests/it/support (EXPORT_ANGLE_BOUND, EXPORT_RATE_BOUND).

usage: check-export.py EXPORTED_DIR IN_PROCESS_DIR VEHICLES   (both DIR/auvN.csv)
"""
import pathlib
import sys

ANGLE, RATE = 1e-12, 1e-12
exported, reference, vehicles = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), int(sys.argv[3])
worst_angle = worst_rate = 0.0
rows = 0
for v in range(vehicles):
    a = (exported / f"auv{v}.csv").read_text().splitlines()
    b = (reference / f"auv{v}.csv").read_text().splitlines()
    if a[0] != b[0] or len(a) != len(b):
        sys.exit(f"error: auv{v}: the export has {len(a) - 1} rows, the run {len(b) - 1} (or another header)")
    for k, (ra, rb) in enumerate(zip(a[1:], b[1:]), start=1):
        ca, cb = ra.split(","), rb.split(",")
        for c, (x, y) in enumerate(zip(ca, cb)):
            if c in (4, 5):
                d = abs(float(x) - float(y))
                worst_angle = max(worst_angle, d)
                if d > ANGLE:
                    sys.exit(f"error: auv{v} row {k} column {c}: θ/ψ off by {d:e} rad > {ANGLE:e}")
            elif 6 <= c <= 15:
                d = abs(float(x) - float(y)) / max(1.0, abs(float(y)))
                worst_rate = max(worst_rate, d)
                if d > RATE:
                    sys.exit(f"error: auv{v} row {k} column {c}: η̇/η̈ off by {d:e} > {RATE:e} (relative)")
            elif x != y:
                sys.exit(f"error: auv{v} row {k} column {c}: {x} in the export, {y} in the run (not bit for bit)")
    rows += len(a) - 1
print(f"export = run: {vehicles} vehicles, {rows} rows; bit for bit but θ, ψ (within {worst_angle:.1e} rad) "
      f"and η̇, η̈ (within {worst_rate:.1e} relative)")
