#!/usr/bin/env bash
# Regenerates the wrinkle-curve files configs/wrinkles/{finger,webxr-right,webxr-left}.json:
# for each rig, handcast-deform writes the bind-pose mesh and joints, and Blender places the
# crease curves on it from the skeleton and exports them
# (clients/blender/place_wrinkle_curves.py; the placement rules are in its header).
#
#   scripts/make-wrinkle-curves.sh
#   HANDCAST_DEFORM=build/server/tools/handcast-deform scripts/make-wrinkle-curves.sh
#   BLENDER=/opt/blender/blender WRINKLE_BLEND_DIR=out/wrinkles scripts/make-wrinkle-curves.sh
#
# HANDCAST_DEFORM: the handcast-deform binary (default build/release/server/tools/handcast-deform;
# this script builds nothing). BLENDER: the Blender binary (default: blender on PATH).
# WRINKLE_BLEND_DIR: also save each rig's Blender scene there, to adjust the curves by hand and
# export them again with clients/blender/export_wrinkle_curves.py.
set -euo pipefail
cd "$(dirname "$0")/.."

deform=${HANDCAST_DEFORM:-build/release/server/tools/handcast-deform}
blender=${BLENDER:-blender}
if [[ ! -x "$deform" ]]; then
  echo "error: $deform not found. Build it first:" >&2
  echo "  cmake --preset release && cmake --build --preset release --target handcast-deform" >&2
  echo "or point HANDCAST_DEFORM at a handcast-deform binary." >&2
  exit 1
fi
if ! command -v "$blender" >/dev/null 2>&1; then
  echo "error: Blender not found ($blender); install it (apt-get install blender) or set BLENDER." >&2
  exit 1
fi

work=$(mktemp -d -t handcast-wrinkles.XXXXXX)
trap 'rm -rf "$work"' EXIT

for rig in finger webxr-right webxr-left; do
  echo "== $rig"
  "$deform" --rig "configs/rigs/$rig.json" --out "$work/$rig.obj" --joints-out "$work/$rig-joints.json"
  blend_args=()
  if [[ -n "${WRINKLE_BLEND_DIR:-}" ]]; then
    mkdir -p "$WRINKLE_BLEND_DIR"
    blend_args=(--blend-out "$WRINKLE_BLEND_DIR/$rig.blend")
  fi
  status=0
  "$blender" -b --factory-startup --python-exit-code 1 \
    --python clients/blender/place_wrinkle_curves.py -- \
    --mesh "$work/$rig.obj" --joints "$work/$rig-joints.json" --rig "$rig" \
    --out "configs/wrinkles/$rig.json" "${blend_args[@]}" >"$work/$rig.log" 2>&1 || status=$?
  grep -v -e '^Blender [0-9]' -e '^Blender quit' -e '^$' "$work/$rig.log" || true
  if [[ $status -ne 0 ]]; then
    echo "error: placing the curves for $rig failed (Blender exit status $status)" >&2
    exit 1
  fi
done
echo
echo "Wrinkle curves written:"
ls -1 configs/wrinkles/*.json | sed 's/^/  /'
