#!/usr/bin/env bash
# Whole-process wall time of woodbake against Blender's Cycles bake of the same mapping, alternated.
#   python3 -m venv ~/bpy && ~/bpy/bin/pip install bpy==5.0.1           # Blender as a Python module
#   python -c "import trimesh; trimesh.creation.icosphere(5).export('ico20k.obj')"
#   BPY=~/bpy/bin/python bash benchmarks/vs_blender.sh ico20k.obj 1024 16 3
# Needs ../shared/peers/blender_wood.py. Prints one line per run: tool mesh res spp seconds.
# woodbake bakes colour only (--maps base), as the peer does; MAPS=default bakes its default PBR maps too.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mesh=$1; res=$2; spp=$3; reps=${4:-3}
BPY=${BPY:-$HOME/bpy/bin/python}
PEER=${PEER:-$here/../shared/peers/blender_wood.py}
SPEC=$here/specimens/pine_straight.png
out=$(mktemp -d)
maps=(--maps base); [ "${MAPS:-base}" = default ] && maps=()
for i in $(seq "$reps"); do
  /usr/bin/time -f "woodbake${MAPS:+ ($MAPS maps)} $mesh $res $spp %e" woodbake "$mesh" -o "$out/wb.glb" -s "$SPEC" --specimen-width 2.5 \
      --axis z -r "$res" --samples "$spp" "${maps[@]}" -q 2>&1 | tail -1
  /usr/bin/time -f "blender $mesh $res $spp %e" "$BPY" "$PEER" "$mesh" "$SPEC" --width 2.5 --axis z --res "$res" \
      --samples "$spp" --threads 2 --margin 16 --margin-type ADJACENT_FACES --out "$out/bl.glb" 2>&1 | tail -1
done
rm -rf "$out"
