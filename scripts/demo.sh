#!/usr/bin/env bash
# The main job, until the streaming server lands: builds handcast and poses the demo rigs
# (the WebXR right hand making a fist, the builtin finger flexed) with handcast-deform.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target handcast-deform
bin=build/release/server/tools/handcast-deform
mkdir -p out/demo
"$bin" --rig configs/rigs/webxr-right.json --pose configs/poses/hand-fist.json --out out/demo/hand-fist.obj --joints-out out/demo/hand-fist-joints.json
"$bin" --rig configs/rigs/webxr-right.json --pose configs/poses/hand-fist.json --weights heat --out out/demo/hand-fist-heat.obj
"$bin" --rig configs/rigs/finger.json --pose configs/poses/finger-flex-90.json --out out/demo/finger-flex-90.obj
"$bin" --rig configs/rigs/finger.json --pose configs/poses/finger-flex-90.json --skinning lbs --out out/demo/finger-flex-90-lbs.obj
"$bin" --rig configs/rigs/finger.json --pose configs/poses/finger-flex-90.json --subdiv 2 --wrinkles on --out out/demo/finger-flex-90-wrinkled.ply
"$bin" --rig configs/rigs/webxr-right.json --pose configs/poses/hand-point.json --subdiv 2 --wrinkles on --out out/demo/hand-point-wrinkled.ply
echo
echo "Posed meshes written to $(pwd)/out/demo/:"
ls -1 out/demo/*.obj out/demo/*.ply | sed 's/^/  /'
