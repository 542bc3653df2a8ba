#!/usr/bin/env bash
# Brings a skinned hand (.glb/.gltf/.dae/.fbx) into handcast in one command, wrinkle curves
# included: handcast-rig import writes the rig JSON (units, axes from the rig's own bone frames,
# limits), handcast-deform writes its bind-pose mesh and joints, Blender places the crease curves
# from the rig's own frames (clients/blender/place_wrinkle_curves.py: each bone from its joint
# to its child, the palm side from the rig's axes), and handcast-rig import writes the rig JSON
# again naming them. Without Blender the rig JSON is written without curves (it streams without
# folds) and the script says so.
#
#   scripts/import-rig.sh ASSET [RIG.json]
#   HANDCAST_BIN=build/release/server/tools BLENDER=/opt/blender/blender scripts/import-rig.sh hand.fbx
#
# RIG.json: default ASSET's folder, <stem>.rig.json; the curves go beside it as
# <stem>.wrinkles.json. HANDCAST_BIN: the folder of handcast-rig and handcast-deform (default
# build/release/server/tools; this script builds nothing). BLENDER: the Blender binary (default:
# blender on PATH). Exit status 0 when the rig JSON is written (with or without curves), 1 when
# not.
set -euo pipefail

if [[ $# -lt 1 || $# -gt 2 ]]; then
  echo "usage: scripts/import-rig.sh ASSET [RIG.json]" >&2
  exit 1
fi
repo=$(cd "$(dirname "$0")/.." && pwd)
bin=${HANDCAST_BIN:-$repo/build/release/server/tools}
blender=${BLENDER:-blender}
asset=$1
stem=$(basename "${asset%.*}")
out=${2:-$(dirname "$asset")/$stem.rig.json}
curves=${out%.json}
curves=${curves%.rig}.wrinkles.json
for tool in handcast-rig handcast-deform; do
  if [[ ! -x "$bin/$tool" ]]; then
    echo "error: $bin/$tool not found. Build it first:" >&2
    echo "  cmake --preset release && cmake --build --preset release --target $tool" >&2
    echo "or point HANDCAST_BIN at the folder of the handcast binaries." >&2
    exit 1
  fi
done

"$bin/handcast-rig" import "$asset" -o "$out"
if ! command -v "$blender" >/dev/null 2>&1; then
  echo "note: Blender not found ($blender): $out has no wrinkle curves (apt-get install blender," >&2
  echo "or set BLENDER, and run this again)" >&2
  exit 0
fi

work=$(mktemp -d -t handcast-import.XXXXXX)
trap 'rm -rf "$work"' EXIT
"$bin/handcast-deform" --rig "$out" --out "$work/bind.obj" --joints-out "$work/joints.json" \
  >"$work/deform.log" 2>&1 || { cat "$work/deform.log" >&2; exit 1; }
status=0
"$blender" -b --factory-startup --python-exit-code 1 \
  --python "$repo/clients/blender/place_wrinkle_curves.py" -- \
  --mesh "$work/bind.obj" --joints "$work/joints.json" --rig "$stem" --out "$curves" \
  >"$work/blender.log" 2>&1 || status=$?
grep -e '^warning' -e 'place_wrinkle_curves' "$work/blender.log" || true
if [[ $status -ne 0 ]]; then
  echo "error: placing the wrinkle curves failed (Blender exit status $status); $out is written" \
    "without them" >&2
  exit 1
fi
"$bin/handcast-rig" import "$asset" -o "$out" --wrinkle-curves "$curves" | tail -n +2 >/dev/null
echo "wrote $out with the wrinkle curves $curves"
