#!/usr/bin/env bash
# The load benchmarks of docs/performance.md, server and tester on this machine:
# handcast-server with configs/load-test.json (16 replayed hands, 4 live streams) and
# handcast-load against it.
#
#   scripts/load-bench.sh [OUT_DIR]     (default out/load-bench; BUILD_DIR to use another build;
#                                        SECTIONS="viewers streams ramp memory" to run some)
#
# Runs, each REPS times (default 3; the table shows medians):
#   viewers of one stream at level 1 — 1, 10, 100, 500 — over WebSocket and over TCP;
#   a ramp of 100 more viewers every 5 s up to 2000, threshold p99 20 ms (WebSocket and TCP);
#   streams held at 60 Hz: one viewer on each of 4, 8, 12, 16 hands at level 1;
#   server RSS with 50 stalled viewers (connected, never reading) against none, and the latency
#   of 10 healthy viewers beside them against alone;
#   acks: 500 viewers of one stream at level 1 acknowledging frames (FRAME_ACK with sparse acks,
#   the default: "on"), acknowledging every frame (--dense-acks: "dense", clients without
#   capability sparse_acks) and without acks (--no-ack: "off"), alternated run by run, over TCP
#   and WebSocket: the server's CPU per viewer, the frame rate and the latency of each, and the
#   ratios to "off" (of the medians, and paired: each run against the "off" run beside it).
# PIN=1 pins the server to CPU 0 and the tester to CPU 1 (taskset), so that neither takes the
# other's core on a 2-core machine.
# Each run writes OUT_DIR/<name>.json and .html; the summary goes to OUT_DIR/summary.md.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/load-bench}
build=${BUILD_DIR:-build/release}
reps=${REPS:-3}
mkdir -p "$out"
if [[ -z "${BUILD_DIR:-}" ]]; then
  cmake --preset release >/dev/null
  cmake --build --preset release -j "$(nproc)" --target handcast-server handcast-load >/dev/null
fi
server_bin=$build/server/app/handcast-server
load_bin=$build/clients/load/handcast-load

port=$((20000 + RANDOM % 20000))
${PIN:+taskset -c 0} "$server_bin" --config configs/load-test.json --port "$port" --tcp-port $((port + 1)) --log-level info \
  > "$out/server.log" 2>&1 &
server_pid=$!
trap 'kill $server_pid 2>/dev/null || true' EXIT
for _ in $(seq 120); do
  grep -q "viewer at" "$out/server.log" 2>/dev/null && break
  sleep 0.5
done
ws=ws://127.0.0.1:$port
tcp=tcp://127.0.0.1:$((port + 1))

run() {  # name, then handcast-load arguments
  local name=$1 r
  shift
  for r in $(seq "${RUN_REPS:-$reps}"); do
    ${PIN:+taskset -c 1} "$load_bin" --quiet --server-pid "$server_pid" --json "$out/$name.$r.json" --report "$out/$name.$r.html" "$@" \
      > "$out/$name.$r.txt" 2>&1 || echo "load-bench: $name run $r failed: $(tail -1 "$out/$name.$r.txt")" >&2
    sleep 1
  done
}

want() { [[ " ${SECTIONS:-viewers streams ramp memory acks} " == *" $1 "* ]]; }

want viewers && for v in 1 10 100 500; do
  run "ws-$v" --url "$ws" --stream hand-0 --viewers "$v" --lod 1 --seconds 10
  run "tcp-$v" --url "$tcp" --stream hand-0 --viewers "$v" --lod 1 --seconds 10
done
want streams && for n in 4 8 12 16; do
  run "streams-$n" --url "$ws" --stream "$(seq -s, -f 'hand-%g' 0 $((n - 1)))" --viewers "$n" --decoders 0 --lod 1 --seconds 10
done
want ramp && RUN_REPS=1 run ramp-ws --url "$ws" --stream hand-0 --viewers 2000 --ramp 100 --step-seconds 5 --lod 1 --decoders 1
want ramp && RUN_REPS=1 run ramp-tcp --url "$tcp" --stream hand-0 --viewers 2000 --ramp 100 --step-seconds 5 --lod 1 --decoders 1

# Memory and isolation: 50 viewers that subscribe at level 2 and then never read (their socket
# buffers fill, the server's bounded queues hold, the stall timeout cuts them off), while 10
# healthy viewers measure their latency; against the same 10 viewers alone.
if want memory; then
  sleep 2
  run healthy-alone --url "$ws" --stream hand-0 --viewers 10 --lod 2 --seconds 20
  "$load_bin" --quiet --stall --server-pid "$server_pid" --json "$out/stalled.json" --url "$ws" --stream hand-0 \
    --viewers 50 --lod 2 --decoders 0 --warmup 0 --seconds 25 > "$out/stalled.txt" 2>&1 &
  stall_pid=$!
  sleep 2
  RUN_REPS=1 run healthy-with-stalled --url "$ws" --stream hand-0 --viewers 10 --lod 2 --seconds 20
  wait $stall_pid || true
fi

if want acks; then
  rm -f "$out"/acks-*
  for r in $(seq "$reps"); do
    for t in tcp ws; do
      url=$tcp
      [[ $t == ws ]] && url=$ws
      RUN_REPS=1 run "acks-$t-on-$r" --url "$url" --stream hand-0 --viewers 500 --lod 1 --seconds 10
      RUN_REPS=1 run "acks-$t-off-$r" --url "$url" --stream hand-0 --viewers 500 --lod 1 --seconds 10 --no-ack
      RUN_REPS=1 run "acks-$t-dense-$r" --url "$url" --stream hand-0 --viewers 500 --lod 1 --seconds 10 --dense-acks
    done
  done
fi

python3 - "$out" <<'EOF'
import json, statistics, sys, glob
out = sys.argv[1]
def runs(name):
    return [json.load(open(p)) for p in sorted(glob.glob(f"{out}/{name}.*.json"))]
def med(js, f):
    v = [f(j) for j in js]
    return statistics.median(v) if v else float('nan')
lines = ["| run | viewers | latency p50 ms | p99 ms | p99.9 ms | server receipt→send p99 ms | fps/viewer min / median | MB/s | CPU % server / tester / machine |",
         "|---|---|---|---|---|---|---|---|---|"]
names = ([f"{t}-{v}" for v in (1, 10, 100, 500) for t in ("ws", "tcp")] + [f"streams-{n}" for n in (4, 8, 12, 16)]
         + ["healthy-alone", "healthy-with-stalled"])
for name in names:
    js = runs(name)
    if not js: continue
    lines.append(f"| {name} | {med(js, lambda j: j['viewers']):.0f} | {med(js, lambda j: j['latency_ms']['p50']):.2f} | "
                 f"{med(js, lambda j: j['latency_ms']['p99']):.2f} | {med(js, lambda j: j['latency_ms']['p999']):.2f} | "
                 f"{med(js, lambda j: j['server_receipt_to_send_ms']['p99']):.2f} | "
                 f"{med(js, lambda j: j['fps_per_viewer']['min']):.1f} / {med(js, lambda j: j['fps_per_viewer']['median']):.1f} | "
                 f"{med(js, lambda j: j['bytes_per_second'])/1e6:.1f} | {med(js, lambda j: j['cpu_percent']['server']):.0f} / "
                 f"{med(js, lambda j: j['cpu_percent']['tester']):.0f} / {med(js, lambda j: j['cpu_percent']['machine']):.0f} |")
for t in ("ws", "tcp"):
    for j in runs(f"ramp-{t}"):
        steps = j["ramp"]["steps"]
        lines.append(f"\nramp {t}: capacity {j['ramp']['capacity']} viewers (p99 < {j['ramp']['threshold_ms']} ms); steps: " +
                     ", ".join(f"{s['viewers']}: p99 {s['latency_ms']['p99']:.1f} ms, {s['fps_median']:.0f} fps, "
                               f"CPU {s['cpu_percent']['server']:.0f}/{s['cpu_percent']['tester']:.0f}/{s['cpu_percent']['machine']:.0f} %"
                               f"{'' if s['held'] else ' (not held)'}" for s in steps))
st = json.load(open(f"{out}/stalled.json"))["server_rss_mb"] if glob.glob(f"{out}/stalled.json") else None
if st: lines.append(f"\nserver RSS with 50 stalled level-2 viewers: {st['start']:.1f} MB before, peak {st['peak']:.1f} MB, {st['end']:.1f} MB at the end")
acks = {}
for t in ("tcp", "ws"):
    for mode in ("on", "dense", "off"):
        js = [j for p in sorted(glob.glob(f"{out}/acks-{t}-{mode}-*.1.json")) for j in [json.load(open(p))]]
        if js: acks[(t, mode)] = js
if acks:
    lines += ["", "500 viewers of hand-0 at level 1: sparse FRAME_ACKs (on), every frame acknowledged (dense), no acks (off), alternated run by run "
              "(medians of the runs):", "",
              "| transport | acks | runs | fps/viewer median (min) | latency p50 ms | p99 ms | server CPU % | server CPU µs per viewer-second | ratio to off |",
              "|---|---|---|---|---|---|---|---|---|"]
    for t in ("tcp", "ws"):
        per = {}
        for mode in ("on", "dense", "off"):
            js = acks.get((t, mode))
            if not js: continue
            per[mode] = med(js, lambda j: j['cpu_percent']['server'] * 1e4 / j['viewers'])
        for mode in ("on", "dense", "off"):
            js = acks.get((t, mode))
            if not js: continue
            ratio = f"{per[mode] / per['off']:.3f}" if mode != "off" and "off" in per and per["off"] > 0 else ""
            # Paired: each run against the "off" run next to it (the machine drifts between
            # repetitions more than between neighbours), median and range of the pairs.
            pairs = []
            for p in sorted(glob.glob(f"{out}/acks-{t}-{mode}-*.1.json")):
                q = p.replace(f"-{mode}-", "-off-")
                if mode != "off" and glob.glob(q):
                    a, b = json.load(open(p)), json.load(open(q))
                    if b['cpu_percent']['server'] > 0:
                        pairs.append(a['cpu_percent']['server'] / a['viewers'] / (b['cpu_percent']['server'] / b['viewers']))
            if pairs:
                ratio += f"; paired {statistics.median(pairs):.3f} ({min(pairs):.2f}–{max(pairs):.2f})"
            lines.append(f"| {t} | {mode} | {len(js)} | {med(js, lambda j: j['fps_per_viewer']['median']):.1f} "
                         f"({med(js, lambda j: j['fps_per_viewer']['min']):.1f}) | {med(js, lambda j: j['latency_ms']['p50']):.2f} | "
                         f"{med(js, lambda j: j['latency_ms']['p99']):.2f} | {med(js, lambda j: j['cpu_percent']['server']):.0f} | "
                         f"{per[mode]:.1f} | {ratio} |")
text = "\n".join(lines) + "\n"
open(f"{out}/summary.md", "w").write(text)
print(text)
EOF
