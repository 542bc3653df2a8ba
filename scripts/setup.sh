#!/usr/bin/env bash
# Installs everything handcast needs on a Debian bookworm machine, as root: the compiler and
# build tools (ccache too: the CMake build compiles through it when it is there), the libraries
# (all Debian packages), and the npm packages (the WebXR hand asset, the Leap recording, three.js
# and the Draco decoder; gnuplot draws handcast-load's report), then builds the browser viewer
# into clients/web/dist (served by handcast-server at /).
# Idempotent: a second run installs nothing and takes a second.
#
#   scripts/setup.sh            build and run
#   scripts/setup.sh --tests    also what the test suite drives (clang for the fuzzers,
#                               clang-format for the format check, Blender for the curve
#                               exporter, Chromium for the viewer test, the Prometheus
#                               Python client for the /metrics parser test)
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libboost-dev libglm-dev libdraco-dev draco libmeshoptimizer-dev libflann-dev liblz4-dev libosd-dev
  nlohmann-json3-dev libeigen3-dev libtinygltf-dev libassimp-dev libembree-dev libspdlog-dev libcli11-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  gnuplot-nox
  libnats-dev nats-server curl
  libssl-dev openssl
  ccache
)
if [[ "${1:-}" == "--tests" ]]; then
  packages+=(clang libclang-rt-14-dev clang-format blender python3-numpy python3-prometheus-client
             chromium)
fi
command -v npm >/dev/null 2>&1 || packages+=(nodejs npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# npm packages pinned in package-lock.json; skipped when node_modules was made from this lock.
lock_hash=$(sha256sum package-lock.json | cut -d' ' -f1)
if [[ "$(cat node_modules/.handcast-lock 2>/dev/null)" != "$lock_hash" ]]; then
  npm ci --no-audit --no-fund --loglevel=error
  echo "$lock_hash" > node_modules/.handcast-lock
fi
test -f node_modules/@webxr-input-profiles/assets/dist/profiles/generic-hand/right.glb
# The web viewer (esbuild, a second): rebuilt when it is missing or a source is newer.
if [[ ! -f clients/web/dist/viewer.js ]] ||
   [[ -n "$(find clients/web/src clients/web/build.mjs protocol/js/handcast-protocol.mjs package-lock.json \
            -newer clients/web/dist/viewer.js -print -quit)" ]]; then
  npm run --silent build:web
fi
test -f clients/web/dist/index.html
echo "setup: ok"
