#!/usr/bin/env bash
# Eq. 7 cost, whole-process wall time and peak RSS: a 4 m glTF box (C = 3.3 on the default 0.6 m log)
# at 512², and a 20 m beam (C ~ 17) at 1024²/16.
#   bash benchmarks/enlarge.sh [REPEATS]
# To compare with another version, run it with PYTHONPATH pointing at that checkout alongside.
set -euo pipefail
reps=${1:-3}
out=$(mktemp -d)
python - "$out" <<'PY'
import sys, trimesh
trimesh.creation.box((4.0, 1.0, 1.0)).export(f"{sys.argv[1]}/box4m.glb")
trimesh.creation.box((20.0, 3.0, 2.0)).export(f"{sys.argv[1]}/beam20.glb")
PY
for i in $(seq "$reps"); do
  /usr/bin/time -f "box4m 512 16: %e s wall, %M KB peak" python -m bake.app.cli "$out/box4m.glb" -o "$out/b.glb" -r 512 -q
  /usr/bin/time -f "beam20 1024 16: %e s wall, %M KB peak" python -m bake.app.cli "$out/beam20.glb" -o "$out/m.glb" -r 1024 -q
done
rm -rf "$out"
