#!/usr/bin/env bash
# The main job: builds handcast and runs handcast-server with its embedded default — the WebXR
# right hand replaying the real Leap recording (npm leapjs-plugins, finger-tap) in a loop as
# stream "hand", and the builtin finger curling as stream "finger" — on 127.0.0.1:8080 (TCP
# 8081). It prints the viewer URL; Ctrl-C stops it. Extra arguments go to the server
# (e.g. scripts/demo.sh --port 9000).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release >/dev/null
cmake --build --preset release -j "$(nproc)" --target handcast-server handcast-view handcast-send handcast-deform
echo "Try it from another terminal:"
echo "  build/release/clients/cli/handcast-view --url ws://127.0.0.1:8080 --stream hand --seconds 5"
exec build/release/server/app/handcast-server "$@"
