#!/usr/bin/env bash
# Renders the README's pictures headless (Blender, Cycles on the CPU): the flexed finger and
# the curled hand with wrinkles off and on, and the stretch map (the seed's Figure 3: red
# compressed, blue none). Needs `scripts/setup.sh --tests` (Blender) and a release build.
#
#   scripts/render-pictures.sh [OUT_DIR]      (default docs/images)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/images}
mkdir -p "$out"
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target handcast-deform
deform=build/release/server/tools/handcast-deform
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
render() { blender -b --factory-startup --python clients/blender/render_meshes.py -- "$@" >"$tmp/blender.log" 2>&1 || { cat "$tmp/blender.log"; exit 1; }; }

# The finger: PIP 75°, level 2.
echo '{"angles": {"index-finger-phalanx-proximal": [25, 0, 0], "index-finger-phalanx-intermediate": [75, 0, 0], "index-finger-phalanx-distal": [35, 0, 0]}}' > "$tmp/finger.json"
for w in off on; do
  "$deform" --rig configs/rigs/finger.json --pose "$tmp/finger.json" --subdiv 2 --wrinkles $w --out "$tmp/finger-$w.ply"
done
render --out "$out/finger-wrinkles.png" --view side --labels "wrinkles off,wrinkles on" "$tmp/finger-off.ply" "$tmp/finger-on.ply"
render --out "$out/finger-stretch.png" --view side --color compression --labels "stretch map" "$tmp/finger-on.ply"

# The WebXR right hand curling its fingers.
for w in off on; do
  "$deform" --rig configs/rigs/webxr-right.json --pose configs/poses/hand-point.json --subdiv 2 --wrinkles $w --out "$tmp/hand-$w.ply" --joints-out "$tmp/joints.json"
done
render --out "$out/hand-wrinkles.png" --view palm --joints "$tmp/joints.json" --labels "wrinkles off,wrinkles on" "$tmp/hand-off.ply" "$tmp/hand-on.ply"
render --out "$out/hand-stretch.png" --view palm --joints "$tmp/joints.json" --color compression --labels "stretch map" "$tmp/hand-on.ply"
echo "pictures in $out/"
ls -1 "$out"/*.png
