#!/usr/bin/env bash
# TLS against plain text, in one run on this machine (docs/serving-over-the-internet.md):
# handcast-server with one replayed hand at level 1, certificates made by openssl for the run,
# handcast-load over ws:// and wss:// in turn.
#
#   scripts/tls-bench.sh [OUT_DIR]     (default out/tls-bench; BUILD_DIR to use another build;
#                                       REPS, default 2; VIEWERS, default 500)
#
# Each rep, for ws:// then wss://: 1 viewer (the server's cost without viewers), VIEWERS viewers
# for 10 s (server CPU, latency p99, transport open = TCP + TLS handshake + upgrade); then a
# restart: the server stopped and started again and VIEWERS viewers opened at once against it
# (what follows a restart when every viewer reconnects), connection setup to WELCOME.
# The summary (server CPU per viewer and its wss/ws ratio, p99s) goes to OUT_DIR/summary.md.
#
# Then the handshakes alone (scripts/tls-handshakes.py, against the TLS TCP port of a server with
# its embedded default streams), each rep for the test CA's ECDSA P-256 certificate and an
# RSA-2048 one: HANDSHAKES (default 500) sequential full handshakes, as many resuming the
# previous session's ticket, and CONCURRENT (default 100) opened at once; p50/p99 medians over
# the reps and the server's CPU per handshake go to OUT_DIR/handshakes.md.
# HANDSHAKES_ONLY=1 skips the viewer runs.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/tls-bench}
build=${BUILD_DIR:-build/release}
reps=${REPS:-2}
viewers=${VIEWERS:-500}
handshakes=${HANDSHAKES:-500}
concurrent=${CONCURRENT:-100}
handshakes_only=${HANDSHAKES_ONLY:-0}
mkdir -p "$out/certs"
if [[ -z "${BUILD_DIR:-}" ]]; then
  cmake --preset release >/dev/null
  cmake --build --preset release -j "$(nproc)" --target handcast-server handcast-load >/dev/null
fi
server_bin=$build/server/app/handcast-server
load_bin=$build/clients/load/handcast-load
tests/integration/make_test_certificates.sh "$out/certs"
recording=$PWD/node_modules/leapjs-plugins/main/transform/finger-tap-54fps.json.lz
[[ -f $recording ]] || { echo "tls-bench: $recording missing (scripts/setup.sh)" >&2; exit 1; }
cat >"$out/server.json" <<JSON
{"format": "handcast-server", "version": 1,
 "security": {"max_connections_per_address": 8192},
 "tls": {"cert": "certs/server.crt", "key": "certs/server.key"},
 "streams": [{"name": "hand", "rig": "$PWD/configs/rigs/webxr-right.json",
              "source": {"type": "leap", "path": "$recording"}, "loop": true, "lods": [0, 1]}]}
JSON
grep -v '"tls"' "$out/server.json" >"$out/server-plain.json"

port=$((20000 + RANDOM % 20000))
server_pid=""
stop_server() { [[ -z $server_pid ]] || { kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; }; server_pid=""; }
trap stop_server EXIT
start_server() {  # CONFIG
  stop_server
  "$server_bin" --config "$1" --port "$port" --tcp-port $((port + 1)) >"$out/server.log" 2>&1 &
  server_pid=$!
  for _ in $(seq 240); do grep -q "viewer at" "$out/server.log" 2>/dev/null && return; sleep 0.25; done
  echo "tls-bench: the server did not start" >&2; tail -3 "$out/server.log" >&2; exit 1
}
load() {  # NAME URL VIEWERS SECONDS
  "$load_bin" --quiet --server-pid "$server_pid" --json "$out/$1.json" --url "$2" --ca "$out/certs/ca.crt" \
    --stream hand --lod 1 --viewers "$3" --seconds "$4" --warmup 1 >"$out/$1.txt" 2>&1 ||
    echo "tls-bench: $1 failed: $(tail -1 "$out/$1.txt")" >&2
}
for r in $(seq "$reps"); do
  [[ $handshakes_only == 1 ]] && break
  for scheme in ws wss; do
    if [[ $scheme == ws ]]; then config=$out/server-plain.json; else config=$out/server.json; fi
    url=$scheme://127.0.0.1:$port
    start_server "$config"
    load "$scheme-1.$r" "$url" 1 5
    load "$scheme-$viewers.$r" "$url" "$viewers" 10
    start_server "$config"  # the restart: every viewer comes back at once
    load "$scheme-restart.$r" "$url" "$viewers" 3
  done
done
stop_server

if [[ $handshakes_only != 1 ]]; then
python3 - "$out" "$reps" "$viewers" <<'PY' | tee "$out/summary.md"
import json, statistics, sys
out, reps, viewers = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def runs(name):
    return [json.load(open(f"{out}/{name}.{r}.json")) for r in range(1, reps + 1)]
med = statistics.median
def cpu(run): return run["cpu_percent"]["server"]
# Server CPU per frame delivered: what a viewer costs, whether or not the machine kept up.
def us_per_frame(run): return cpu(run) / 100 * run["seconds"] / max(1, run["frames_received"]) * 1e6
rows, cost = [], {}
for s in ("ws", "wss"):
    base, full, restart = runs(f"{s}-1"), runs(f"{s}-{viewers}"), runs(f"{s}-restart")
    per_viewer = (med([cpu(f) for f in full]) - med([cpu(b) for b in base])) / (viewers - 1)
    cost[s] = (per_viewer, med([us_per_frame(f) for f in full]))
    rows.append((s, med([f["viewers"] for f in full]), med([cpu(b) for b in base]), med([cpu(f) for f in full]),
                 per_viewer, cost[s][1], med([f["fps_per_viewer"]["median"] for f in full]),
                 med([f["latency_ms"]["p99"] for f in full]),
                 med([f["transport_open_ms"]["p50"] for f in full]), med([f["transport_open_ms"]["p99"] for f in full]),
                 med([x["connection_setup_ms"]["p99"] for x in restart]), med([x["connection_setup_ms"]["max"] for x in restart]),
                 med([x["viewers"] for x in restart]), med([f["cpu_percent"]["machine"] for f in full])))
print(f"| scheme | viewers | server CPU, 1 viewer (% of a core) | server CPU, {viewers} | CPU per viewer (% of a core) | server CPU per frame sent (µs) | frames/s per viewer | latency p99 (ms) | open p50 (ms) | open p99 (ms) | after a restart: setup p99 (ms) | all back within (ms) | back | machine busy (%) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print("| %s | %d | %.1f | %.1f | %.3f | %.1f | %.1f | %.1f | %.1f | %.1f | %.0f | %.0f | %d | %.0f |" % r)
print(f"\nwss/ws: server CPU per viewer {cost['wss'][0] / cost['ws'][0]:.2f}, per frame sent {cost['wss'][1] / cost['ws'][1]:.2f} "
      f"(medians of {reps} runs; open = TCP connect + TLS handshake + WebSocket upgrade, {viewers} viewers opening at once)")
PY
fi

# The handshakes: each cert kind in turn every rep, the server started afresh for each.
[[ -f $out/certs/rsa.crt ]] ||
  openssl req -x509 -newkey rsa:2048 -nodes -keyout "$out/certs/rsa.key" -out "$out/certs/rsa.crt" \
    -subj /CN=127.0.0.1 -addext subjectAltName=IP:127.0.0.1,DNS:localhost -days 2 2>/dev/null
for r in $(seq "$reps"); do
  for kind in ecdsa rsa; do
    if [[ $kind == ecdsa ]]; then cert=$out/certs/server.crt key=$out/certs/server.key ca=$out/certs/ca.crt
    else cert=$out/certs/rsa.crt key=$out/certs/rsa.key ca=$out/certs/rsa.crt; fi
    stop_server
    "$server_bin" --tls-cert "$cert" --tls-key "$key" --port "$port" --tcp-port $((port + 1)) >"$out/server.log" 2>&1 &
    server_pid=$!
    for _ in $(seq 240); do grep -q "viewer at" "$out/server.log" 2>/dev/null && break; sleep 0.25; done
    hs=(scripts/tls-handshakes.py 127.0.0.1 $((port + 1)) "$ca" --server-pid "$server_pid")
    "${hs[@]}" --label "$kind full" --sequential "$handshakes" --json "$out/hs-$kind-full.$r.json"
    "${hs[@]}" --label "$kind resumed" --sequential "$handshakes" --resume --json "$out/hs-$kind-resumed.$r.json"
    "${hs[@]}" --label "$kind" --sequential 0 --concurrent "$concurrent" --json "$out/hs-$kind-concurrent.$r.json"
  done
done
stop_server
python3 - "$out" "$reps" <<'PY' | tee "$out/handshakes.md"
import json, statistics, sys
out, reps = sys.argv[1], int(sys.argv[2])
med = statistics.median
def runs(name): return [json.load(open(f"{out}/hs-{name}.{r}.json")) for r in range(1, reps + 1)]
print("| certificate | sequential full: p50 / p99 (ms) | server CPU (ms) | resumed: p50 / p99 (ms) | server CPU (ms) | resumed | at once: n, p50 / p99 (ms) | all within (ms) |")
print("|---|---|---|---|---|---|---|---|")
for kind, name in (("ecdsa", "ECDSA P-256"), ("rsa", "RSA-2048")):
    f = [x["sequential"] for x in runs(f"{kind}-full")]
    s = [x["sequential"] for x in runs(f"{kind}-resumed")]
    c = [x["concurrent"] for x in runs(f"{kind}-concurrent")]
    print("| %s (%s) | %.2f / %.2f | %.3f | %.2f / %.2f | %.3f | %d/%d | %d, %.1f / %.1f | %.0f |" % (
        name, f[0]["version"], med(x["p50_ms"] for x in f), med(x["p99_ms"] for x in f), med(x["server_cpu_ms"] for x in f),
        med(x["p50_ms"] for x in s), med(x["p99_ms"] for x in s), med(x["server_cpu_ms"] for x in s),
        med(x["resumed"] for x in s), s[0]["n"], c[0]["n"], med(x["p50_ms"] for x in c), med(x["p99_ms"] for x in c),
        med(x["all_within_ms"] for x in c)))
print(f"\nmedians of {reps} reps; a handshake is TCP connect + TLS handshake with the certificate verified (Python's ssl, OpenSSL)")
PY
