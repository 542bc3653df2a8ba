#!/usr/bin/env bash
# Cluster benchmarks (issue 6), everything on this machine over loopback:
#
#   scripts/cluster-bench.sh [OUT_DIR]     (default out/cluster-bench; summary in OUT_DIR/summary.md)
#
#   a. latency of the edge hop: the same load (10 and 100 viewers, level 1, stream "hand", 60 Hz,
#      WebSocket) against an all-in-one server (--role all) and through compute → nats-server →
#      edge; capture→received p50/p99 of both and the difference, REPS times (medians).
#   b. viewers held at 60 Hz: 1 compute + 1 NATS + 3 edges against one all-in-one server, with
#      150, 300, 600, 900 viewers (3 handcast-load processes in parallel, a third each; in the
#      cluster each against its own edge); p99, fps per viewer, CPU of every process from
#      /proc/<pid>/stat; the edge's CPU per 100 viewers and the compute's CPU with no edges, with
#      idle edges and with viewers.
#   c. recovery: an edge killed (-9) and restarted on its port, until a fresh viewer gets a frame;
#      one of 3 NATS nodes killed under a viewer (the longest gap between its frames, from a small
#      protocol probe over TCP, and handcast-load's frames against expected); the compute killed
#      (-9), until the edge's /api/streams no longer lists its streams (default --node-timeout 2).
#
# Environment: BUILD_DIR (default build/release if it has the server, else build); REPS (3);
# QUICK=1 (1 rep, shorter runs, fewer steps: about 3 minutes instead of about 12); BENCH_PORT
# (first port, default 23000, below the kernel's ephemeral range; uses BENCH_PORT..+199);
# STEPS ("150 300 600 900"); LAT_SECONDS (the latency runs' length, default 10); SECTIONS ("latency capacity recovery"); SUMMARY_ONLY=1 (write
# the summary again from OUT_DIR's files).
# Timings on a shared machine are noisy: each figure is a median over REPS where it says so.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/cluster-bench}
if [[ -n ${BUILD_DIR:-} ]]; then
  build=$BUILD_DIR
elif [[ -x build/release/server/app/handcast-server ]]; then
  build=build/release
else
  build=build
fi
server_bin=$build/server/app/handcast-server
load_bin=$build/clients/load/handcast-load
view_bin=$build/clients/cli/handcast-view
quick=${QUICK:-0}
[[ $quick == 1 ]] && reps=${REPS:-1} || reps=${REPS:-3}
[[ $quick == 1 ]] && secs=4 || secs=10
secs=${LAT_SECONDS:-$secs}  # the edge-hop latency runs (longer runs: a steadier p99)
[[ $quick == 1 ]] && steps=${STEPS:-150 450} || steps=${STEPS:-150 300 600 900}
[[ $quick == 1 ]] && step_secs=5 || step_secs=8
[[ $quick == 1 ]] && cap_reps=${CAP_REPS:-1} || cap_reps=${CAP_REPS:-2}
port0=${BENCH_PORT:-23000}
sections=${SECTIONS:-latency capacity recovery}

die() { echo "cluster-bench: $*" >&2; exit 1; }
nats_bin=$(command -v nats-server || true)
[[ -n $nats_bin ]] || die "nats-server not found: run scripts/setup.sh (it installs Debian's nats-server)"
for b in "$server_bin" "$load_bin" "$view_bin"; do
  [[ -x $b ]] || die "no $b: run scripts/setup.sh, then build (cmake --preset release && cmake --build --preset release), or set BUILD_DIR"
done
command -v curl >/dev/null || die "curl not found: run scripts/setup.sh"
mkdir -p "$out"
if [[ ${SUMMARY_ONLY:-0} == 1 ]]; then
  sections=""  # only the summary, from the files of an earlier run
else
  rm -f "$out"/*.json "$out"/*.txt "$out"/*.log "$out"/*.tsv
fi
want() { [[ " $sections " == *" $1 "* ]]; }
log() { echo "cluster-bench: $(date +%T) $*" >&2; }

# Ports: NATS clients port0+0..2, routes +10..12, monitoring +20..22; all-in-one +100/+101;
# compute +110/+111; edges +120+2i/+121+2i.
nats_c() { echo $((port0 + $1)); }
nats_r() { echo $((port0 + 10 + $1)); }
nats_m() { echo $((port0 + 20 + $1)); }
aio_http=$((port0 + 100)) aio_tcp=$((port0 + 101)) comp_http=$((port0 + 110)) comp_tcp=$((port0 + 111))
edge_http() { echo $((port0 + 120 + 2 * $1)); }
edge_tcp() { echo $((port0 + 121 + 2 * $1)); }
for p in $(seq "$port0" $((port0 + 199))); do
  (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null && die "port $p is in use: set BENCH_PORT to another range"
done

# Every process this script starts, by pid (only these are ever killed).
declare -A pid_of=()
cleanup() {
  local p
  for p in "${pid_of[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pid_of[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

start() {  # name, command...: log in $out/name.log (appended: restarts keep the history)
  local name=$1
  shift
  echo "=== $(date +%T.%N) $*" >>"$out/$name.log"
  "$@" >>"$out/$name.log" 2>&1 &
  pid_of[$name]=$!
}
stop() {  # name [signal]
  local p=${pid_of[$1]:-}
  [[ -n $p ]] || return 0
  kill "-${2:-TERM}" "$p" 2>/dev/null || true
  for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
  kill -KILL "$p" 2>/dev/null || true
  wait "$p" 2>/dev/null || true
  unset "pid_of[$1]"
}
wait_http() {  # name, port, path: until it answers 200 (the process must stay alive)
  for _ in $(seq 600); do
    curl -fsS -o /dev/null "http://127.0.0.1:$2$3" 2>/dev/null && return 0
    kill -0 "${pid_of[$1]}" 2>/dev/null || die "$1 exited: $(tail -3 "$out/$1.log" | tr '\n' ' ')"
    sleep 0.1
  done
  die "$1 not ready on port $2 after 60 s"
}
wait_streams() {  # edge port, stream names...: until its /api/streams lists them all
  local port=$1
  shift
  for _ in $(seq 200); do
    curl -fsS "http://127.0.0.1:$port/api/streams" 2>/dev/null | python3 -c '
import json, sys
names = {s["name"] for s in json.load(sys.stdin)["streams"]}
sys.exit(0 if set(sys.argv[1:]) <= names else 1)' "$@" && return 0
    sleep 0.1
  done
  die "edge on port $port does not list $* after 20 s"
}
now_ms() { date +%s%3N; }

nats_urls() {  # indices → nats://...,nats://...
  local u=() i
  for i in "$@"; do u+=("nats://127.0.0.1:$(nats_c "$i")"); done
  (IFS=,; echo "${u[*]}")
}
start_nats() {  # index, cluster size
  local i=$1 n=$2 routes=() j
  local args=(-a 127.0.0.1 -p "$(nats_c "$i")" -m "$(nats_m "$i")" -n "bench-nats-$i")
  if ((n > 1)); then
    for ((j = 0; j < n; j++)); do ((j != i)) && routes+=("nats-route://127.0.0.1:$(nats_r "$j")"); done
    args+=(--cluster_name handcast-bench --cluster "nats://127.0.0.1:$(nats_r "$i")" --routes "$(IFS=,; echo "${routes[*]}")")
  fi
  # The configs/cluster settings that matter here (write_deadline) come from a config file.
  printf 'write_deadline: "2s"\n' >"$out/nats-bench.conf"
  start "nats-$i" "$nats_bin" -c "$out/nats-bench.conf" "${args[@]}"
  wait_http "nats-$i" "$(nats_m "$i")" /healthz
}
start_aio() {
  start aio "$server_bin" --role all --port "$aio_http" --tcp-port "$aio_tcp"
  wait_http aio "$aio_http" /healthz
}
start_compute() {  # nats url list
  start compute "$server_bin" --role compute --nats "$1" --node-name c1 --port "$comp_http" --tcp-port "$comp_tcp"
  wait_http compute "$comp_http" /healthz
}
start_edge() {  # index, nats url list
  start "edge-$1" "$server_bin" --role edge --nats "$2" --node-name "e$1" --port "$(edge_http "$1")" --tcp-port "$(edge_tcp "$1")"
  wait_http "edge-$1" "$(edge_http "$1")" /healthz
}

# CPU: utime+stime ticks of the named processes, and the machine's busy/total ticks.
cpu_snap() {  # file, names...
  local f=$1 n
  shift
  {
    echo "machine $(awk '/^cpu /{b=$2+$3+$4+$7+$8+$9; print b, b+$5+$6}' /proc/stat)"
    for n in "$@"; do
      local p=${pid_of[$n]:-}
      [[ -n $p && -r /proc/$p/stat ]] && echo "$n $(awk '{sub(/^.*\) /, ""); print $12 + $13}' "/proc/$p/stat")"
    done
    echo "wall $(now_ms)"
  } >"$f"
}
cpu_diff() {  # before, after → tsv "name cpu%" (100 % = one core)
  python3 - "$1" "$2" "$(getconf CLK_TCK)" <<'EOF'
import sys
def read(p): return {l.split()[0]: [float(x) for x in l.split()[1:]] for l in open(p)}
a, b, hz = read(sys.argv[1]), read(sys.argv[2]), float(sys.argv[3])
wall = (b["wall"][0] - a["wall"][0]) / 1000
for k in b:
    if k in ("wall",) or k not in a: continue
    if k == "machine":
        busy, total = b[k][0] - a[k][0], b[k][1] - a[k][1]
        print(f"machine\t{100 * busy / total if total else 0:.1f}")  # % of all cores
    else:
        print(f"{k}\t{100 * (b[k][0] - a[k][0]) / hz / wall:.1f}")
EOF
}

# A viewer over TCP that records the arrival of every FRAME (handcast-load and handcast-view
# report latency and fps, not the longest gap between frames). PROTOCOL.md sections 1-5.
gap_probe() {  # tcp url, stream, lod, seconds, json out
  python3 - "$@" <<'EOF'
import json, socket, struct, sys, time
url, stream, lod, seconds, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
host, port = url.removeprefix("tcp://").rsplit(":", 1)
def msg(t, payload, flags=0): return struct.pack("<BBBBI", 0xC8, 1, t, flags, len(payload)) + payload
def s(x): b = x.encode(); return struct.pack("<H", len(b)) + b
def now_us(): return int(time.time() * 1e6)
sock = socket.create_connection((host, int(port)), timeout=5)
sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
sock.sendall(msg(0x01, struct.pack("<HBI", 1, 1, 0) + s("") + s("cluster-bench gap probe")))  # HELLO, viewer
sock.sendall(msg(0x20, struct.pack("<I", 0) + s(stream) + bytes([lod])))  # SUBSCRIBE by name
sock.settimeout(0.2)
buf = b""; arrivals = []; seqs = []; errors = []; t0 = time.monotonic(); t_end = t0 + seconds; wall0 = time.time()
while time.monotonic() < t_end:
    try:
        data = sock.recv(1 << 20)
    except socket.timeout:
        continue
    if not data: errors.append("closed"); break
    buf += data
    while len(buf) >= 8:
        magic, ver, typ, flags, n = struct.unpack_from("<BBBBI", buf)
        if magic != 0xC8: errors.append("bad magic"); t_end = 0; break
        if len(buf) < 8 + n: break
        p = buf[8:8 + n]; buf = buf[8 + n:]
        if typ == 0x23: arrivals.append(time.monotonic()); seqs.append(struct.unpack_from("<Q", p, 4)[0])
        elif typ == 0x04: sock.sendall(msg(0x05, p[:8] + struct.pack("<QQ", now_us(), now_us())))  # PONG
        elif typ == 0x03: errors.append(p[5:].decode("utf-8", "replace"))
gaps = [b - a for a, b in zip(arrivals, arrivals[1:])]
i = max(range(len(gaps)), key=gaps.__getitem__) if gaps else None
r = {"frames": len(arrivals), "seconds": seconds, "max_gap_ms": round(max(gaps) * 1e3, 1) if gaps else None,
     "max_gap_at_s": round(arrivals[i] - t0, 3) if i is not None else None,
     "gaps_over_50ms": sum(g > 0.05 for g in gaps),
     "start_wall_ms": round(wall0 * 1e3),
     # after the first frame (a late joiner's keyframe may be older than the frames after it)
     "sequence_skipped": sum(max(0, b - a - 1) for a, b in zip(seqs[1:], seqs[2:])),
     "skips": [[round(arrivals[k + 2] - t0, 3), seqs[k + 2] - seqs[k + 1] - 1] for k in range(len(seqs) - 2) if seqs[k + 2] - seqs[k + 1] != 1][:10],
     "errors": errors[:5]}
json.dump(r, open(out, "w"))
EOF
}

load() {  # json name, url, viewers, seconds, extra args...: one handcast-load run
  local name=$1 url=$2 v=$3 s=$4
  shift 4
  "$load_bin" --quiet --json "$out/$name.json" --url "$url" --stream hand --viewers "$v" --lod 1 --decoders 1 \
    --seconds "$s" "$@" >"$out/$name.txt" 2>&1 || log "$name failed: $(tail -1 "$out/$name.txt")"
}

# ---- a. latency added by the edge hop ----
if want latency; then
  log "a. latency: all-in-one and compute → NATS → edge, both up, runs interleaved, $reps reps"
  start_nats 0 1
  start_compute "$(nats_urls 0)"
  start_edge 0 "$(nats_urls 0)"
  wait_streams "$(edge_http 0)" hand
  start_aio
  for r in $(seq "$reps"); do
    for v in 10 100; do
      load "lat-aio-$v.$r" "ws://127.0.0.1:$aio_http" "$v" "$secs" --server-pid "${pid_of[aio]}"
      sleep 1
      load "lat-edge-$v.$r" "ws://127.0.0.1:$(edge_http 0)" "$v" "$secs" --server-pid "${pid_of[edge-0]}"
      sleep 1
    done
  done
  stop aio; stop edge-0; stop compute; stop nats-0
fi

# ---- b. viewers held at 60 Hz ----
step_run() {  # topology (aio|cluster), total viewers, rep: 3 testers in parallel, CPU sampled
  local topo=$1 total=$2 rep=$3 per=$(($2 / 3)) i names=()
  local pids=()
  for i in 0 1 2; do
    local url
    if [[ $topo == aio ]]; then url=ws://127.0.0.1:$aio_http; else url=ws://127.0.0.1:$(edge_http "$i"); fi
    load "cap-$topo-$total.r$rep.t$i" "$url" "$per" "$step_secs" &
    pids+=($!)
  done
  if [[ $topo == aio ]]; then names=(aio); else names=(compute nats-0 edge-0 edge-1 edge-2); fi
  # Sample inside the measured window: connections (up to ~1 s for 300 viewers) and the 1 s
  # warm-up first.
  sleep 3
  cpu_snap "$out/cpu-a" "${names[@]}"
  sleep $((step_secs - 2))
  cpu_snap "$out/cpu-b" "${names[@]}"
  cpu_diff "$out/cpu-a" "$out/cpu-b" | sed "s/^/$topo\t$total\t$rep\t/" >>"$out/cpu.tsv"
  for p in "${pids[@]}"; do wait "$p" || true; done
  sleep 2
}
idle_cpu() {  # label, seconds, names...
  local label=$1 s=$2
  shift 2
  cpu_snap "$out/cpu-a" "$@"
  sleep "$s"
  cpu_snap "$out/cpu-b" "$@"
  cpu_diff "$out/cpu-a" "$out/cpu-b" | sed "s/^/$label\t0\t1\t/" >>"$out/cpu.tsv"
}
if want capacity; then
  log "b. capacity: all-in-one and 1 compute + NATS + 3 edges both up (idle ~0 % each), steps $steps viewers (3 testers), aio and cluster steps alternating, $cap_reps reps"
  start_aio
  start_nats 0 1
  start_compute "$(nats_urls 0)"
  sleep 2
  idle_cpu aio-idle 4 aio
  idle_cpu compute-no-edges 4 compute nats-0
  for i in 0 1 2; do start_edge "$i" "$(nats_urls 0)"; done
  for i in 0 1 2; do wait_streams "$(edge_http "$i")" hand; done
  sleep 1
  idle_cpu cluster-edges-idle 4 compute nats-0 edge-0 edge-1 edge-2
  for r in $(seq "$cap_reps"); do
    for n in $steps; do
      step_run aio "$n" "$r"
      step_run cluster "$n" "$r"
    done
  done
  curl -fsS "http://127.0.0.1:$(edge_http 0)/metrics" >"$out/cap-edge-0.metrics.txt" || true
  curl -fsS "http://127.0.0.1:$comp_http/metrics" >"$out/cap-compute.metrics.txt" || true
  stop aio; stop edge-0; stop edge-1; stop edge-2; stop compute; stop nats-0
fi

# ---- c. recovery ----
if want recovery; then
  log "c1. edge killed (-9) and restarted on its port: kill → first frame of a fresh viewer"
  start_nats 0 1
  start_compute "$(nats_urls 0)"
  start_edge 0 "$(nats_urls 0)"
  wait_streams "$(edge_http 0)" hand
  for r in $(seq "$reps"); do
    sleep 1
    t0=$(now_ms)
    kill -KILL "${pid_of[edge-0]}"
    wait "${pid_of[edge-0]}" 2>/dev/null || true
    start edge-0 "$server_bin" --role edge --nats "$(nats_urls 0)" --node-name e0 --port "$(edge_http 0)" --tcp-port "$(edge_tcp 0)"
    tries=0
    # A fresh viewer right after the restart; until the edge listens and knows the stream
    # (it learns it from the next announcement, every 0.5 s), a try fails and the next follows.
    until "$view_bin" --url "ws://127.0.0.1:$(edge_http 0)" --stream hand --lod 1 --frames 1 --seconds 5 \
      --json "$out/rec-edge.$r.view.json" >"$out/rec-edge.$r.view.txt" 2>&1; do
      tries=$((tries + 1))
      ((tries < 200)) || die "no frame through the restarted edge: $(tail -1 "$out/rec-edge.$r.view.txt")"
      sleep 0.02
    done
    t1=$(now_ms)
    echo "{\"kill_to_first_frame_ms\": $((t1 - t0)), \"failed_tries\": $tries}" >"$out/rec-edge.$r.json"
    log "  rep $r: kill → first frame $((t1 - t0)) ms ($tries failed tries)"
  done

  log "c3. compute killed (-9): kill → its streams gone from the edge's /api/streams (node timeout 2 s)"
  for r in $(seq "$reps"); do
    wait_streams "$(edge_http 0)" hand
    sleep 1
    t0=$(now_ms)
    kill -KILL "${pid_of[compute]}"
    wait "${pid_of[compute]}" 2>/dev/null || true
    unset "pid_of[compute]"
    until ! curl -fsS "http://127.0.0.1:$(edge_http 0)/api/streams" | grep -q '"compute_node": "c1"'; do
      (($(now_ms) - t0 < 15000)) || die "the edge still lists c1's streams 15 s after the kill"
      sleep 0.05
    done
    t1=$(now_ms)
    echo "{\"kill_to_removed_ms\": $((t1 - t0))}" >"$out/rec-compute.$r.json"
    log "  rep $r: kill → streams gone from /api/streams $((t1 - t0)) ms"
    start_compute "$(nats_urls 0)"
  done
  stop edge-0; stop compute; stop nats-0

  log "c2. one of 3 NATS nodes killed under a viewer: longest gap between frames"
  for i in 0 1 2; do start_nats "$i" 3; done
  for i in 0 1 2; do
    for _ in $(seq 100); do
      curl -fsS "http://127.0.0.1:$(nats_m "$i")/routez" | grep -q '"num_routes": 2' && break
      sleep 0.1
    done
  done
  all3=$(nats_urls 0 1 2)
  start_compute "$all3"
  start_edge 0 "$all3"
  wait_streams "$(edge_http 0)" hand
  gap_secs=$((quick == 1 ? 8 : 10))
  for r in $(seq "$reps"); do
    sleep 1
    # The NATS node the compute node is on (its frames must find another way).
    victim_url=$(curl -fsS "http://127.0.0.1:$comp_http/metrics" | sed -n 's/^handcast_nats_server{url="\(.*\)"} 1$/\1/p')
    edge_url=$(curl -fsS "http://127.0.0.1:$(edge_http 0)/metrics" | sed -n 's/^handcast_nats_server{url="\(.*\)"} 1$/\1/p')
    victim=$(($(echo "$victim_url" | sed 's/.*://') - port0))
    gap_probe "tcp://127.0.0.1:$(edge_tcp 0)" hand 1 "$gap_secs" "$out/rec-nats.$r.gap.json" &
    probe=$!
    load "rec-nats.$r.load" "ws://127.0.0.1:$(edge_http 0)" 10 $((gap_secs - 2)) --warmup 0.5 &
    lp=$!
    sleep 3
    t_kill=$(now_ms)
    kill -KILL "${pid_of[nats-$victim]}"
    wait "${pid_of[nats-$victim]}" 2>/dev/null || true
    unset "pid_of[nats-$victim]"
    wait "$probe" || true
    wait "$lp" || true
    python3 - "$out/rec-nats.$r.gap.json" "$victim_url" "$edge_url" "$t_kill" <<'EOF'
import json, sys
j = json.load(open(sys.argv[1])); j["killed"] = sys.argv[2]; j["compute_on"] = sys.argv[2]; j["edge_on"] = sys.argv[3]
j["kill_at_s"] = round((int(sys.argv[4]) - j["start_wall_ms"]) / 1e3, 3)
json.dump(j, open(sys.argv[1], "w"))
EOF
    log "  rep $r: killed NATS $victim_url (edge on $edge_url): $(cat "$out/rec-nats.$r.gap.json")"
    start_nats "$victim" 3
    for _ in $(seq 100); do
      curl -fsS "http://127.0.0.1:$(nats_m "$victim")/routez" | grep -q '"num_routes": 2' && break
      sleep 0.1
    done
    sleep 1
  done
  curl -fsS "http://127.0.0.1:$(edge_http 0)/metrics" >"$out/rec-nats-edge.metrics.txt" || true
  curl -fsS "http://127.0.0.1:$comp_http/metrics" >"$out/rec-nats-compute.metrics.txt" || true
  stop edge-0; stop compute
  for i in 0 1 2; do stop "nats-$i"; done
fi

# ---- summary ----
python3 - "$out" "$reps" "$secs" "$step_secs" <<'EOF'
import glob, json, os, statistics, sys
out, reps, secs, step_secs = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
def js(pattern): return [json.load(open(p)) for p in sorted(glob.glob(f"{out}/{pattern}"))]
def med(v): v = [x for x in v if x is not None]; return statistics.median(v) if v else float("nan")
L = [f"# handcast cluster bench\n", f"Loopback, one 2-core machine shared by every process (and other jobs); medians of {reps} reps where it says so.\n"]

lat = {}
for topo in ("aio", "edge"):
    for v in (10, 100):
        r = js(f"lat-{topo}-{v}.*.json")
        if r: lat[topo, v] = r
if lat:
    L += [f"## a. Latency added by the edge hop (WebSocket, level 1, stream hand, 60 Hz, {secs} s, median of {reps})\n",
          "| viewers | all-in-one p50 / p99 ms | compute → NATS → edge p50 / p99 ms | added p50 / p99 ms | fps/viewer min (aio / edge) | server CPU % (aio / edge) |",
          "|---|---|---|---|---|---|"]
    for v in (10, 100):
        if ("aio", v) not in lat or ("edge", v) not in lat: continue
        a, e = lat["aio", v], lat["edge", v]
        ap50, ap99 = med([j["latency_ms"]["p50"] for j in a]), med([j["latency_ms"]["p99"] for j in a])
        ep50, ep99 = med([j["latency_ms"]["p50"] for j in e]), med([j["latency_ms"]["p99"] for j in e])
        # the added latency per rep (aio and edge runs of a rep are back to back), then the median
        d50 = med([y["latency_ms"]["p50"] - x["latency_ms"]["p50"] for x, y in zip(a, e)])
        d99 = med([y["latency_ms"]["p99"] - x["latency_ms"]["p99"] for x, y in zip(a, e)])
        L.append(f"| {v} | {ap50:.2f} / {ap99:.2f} | {ep50:.2f} / {ep99:.2f} | {d50:+.2f} / {d99:+.2f} | "
                 f"{med([j['fps_per_viewer']['min'] for j in a]):.1f} / {med([j['fps_per_viewer']['min'] for j in e]):.1f} | "
                 f"{med([j['cpu_percent']['server'] for j in a]):.0f} / {med([j['cpu_percent']['server'] for j in e]):.0f} |")
    L.append("\nPer rep (p99 ms, aio → edge): " + "; ".join(
        f"{v} viewers: " + ", ".join(f"{x['latency_ms']['p99']:.2f} → {y['latency_ms']['p99']:.2f}" for x, y in zip(lat['aio', v], lat['edge', v]))
        for v in (10, 100) if ("aio", v) in lat and ("edge", v) in lat) + "\n")

cpu = {}  # (topo, n) → name → [per rep]
if os.path.exists(f"{out}/cpu.tsv"):
    for line in open(f"{out}/cpu.tsv"):
        topo, n, rep, name, pct = line.split("\t")
        cpu.setdefault((topo, int(n)), {}).setdefault(name, []).append(float(pct))
cpu = {k: {name: med(v) for name, v in d.items()} for k, d in cpu.items()}
caps = {}
for topo in ("aio", "cluster"):
    steps = sorted({int(os.path.basename(p).split(".")[0].split("-")[2]) for p in glob.glob(f"{out}/cap-{topo}-*.r*.t*.json")})
    rows = []
    for n in steps:
        reps_ = sorted({os.path.basename(p).split(".")[1] for p in glob.glob(f"{out}/cap-{topo}-{n}.r*.t*.json")})
        per = []
        for rp in reps_:
            t = js(f"cap-{topo}-{n}.{rp}.t*.json")
            per.append(dict(p99=max(j["latency_ms"]["p99"] for j in t), fmin=min(j["fps_per_viewer"]["min"] for j in t),
                            fmed=med([j["fps_per_viewer"]["median"] for j in t]), got=sum(j["viewers"] for j in t),
                            tester=sum(j["cpu_percent"]["tester"] for j in t), errors=sum(j["errors"] for j in t),
                            dropped=sum(j["frames_dropped"] for j in t)))
        row = {k: med([p[k] for p in per]) for k in per[0]}
        row.update(n=n, reps=len(per), per_rep=per, cpu=cpu.get((topo, n), {}))
        rows.append(row)
    caps[topo] = rows
if any(caps.values()):
    L += [f"## b. Viewers held at 60 Hz (level 1, WebSocket, 3 handcast-load processes in parallel, {step_secs} s a step)\n",
          "Per rep: p99 = the worst of the 3 testers' p99, fps = per viewer, min over all viewers / median of the testers' medians; the table shows the median over reps (aio and cluster steps alternate, so slow moments of the shared machine hit both). "
          "Held: p99 < 20 ms and every viewer ≥ 57 fps. CPU: % of one core, from /proc/<pid>/stat inside the measured window; machine: % of both cores.\n",
          "| setup | viewers (connected) | p99 ms (per rep) | fps min / median | dropped | held | CPU % server side | CPU % testers | machine % |",
          "|---|---|---|---|---|---|---|---|---|"]
    for topo, rows in caps.items():
        for r in rows:
            c = r["cpu"]
            side = (f"aio {c.get('aio', float('nan')):.0f}" if topo == "aio" else
                    f"compute {c.get('compute', float('nan')):.0f}, nats {c.get('nats-0', float('nan')):.0f}, edges " +
                    "/".join(f"{c.get(f'edge-{i}', float('nan')):.0f}" for i in range(3)))
            held = r["p99"] < 20 and r["fmin"] >= 57
            L.append(f"| {'all-in-one' if topo == 'aio' else '1 compute + 3 edges'} | {r['n']} ({r['got']:.0f}) | {r['p99']:.1f} ({', '.join('%.1f' % p['p99'] for p in r['per_rep'])}) | "
                     f"{r['fmin']:.1f} / {r['fmed']:.1f} | {r['dropped']:.0f} | {'yes' if held else 'no'} | {side} | {r['tester']:.0f} | "
                     f"{c.get('machine', float('nan')):.0f} |")
    L.append("")
    for topo, rows in caps.items():
        held = [r["n"] for r in rows if r["p99"] < 20 and r["fmin"] >= 57]
        held_med = [r["n"] for r in rows if r["p99"] < 20 and r["fmed"] >= 57]
        L.append(f"- {'all-in-one' if topo == 'aio' else '1 compute + 3 edges'}: largest count held {max(held) if held else 'none of the steps'}"
                 f" (with the median viewer ≥ 57 fps instead of every viewer: {max(held_med) if held_med else 'none'})")
    idle = {k[0]: v for k, v in cpu.items() if k[1] == 0}
    if idle:
        L.append("\nIdle CPU % (no viewers): " + "; ".join(f"{k}: " + ", ".join(f"{n} {p:.1f}" for n, p in v.items() if n != "machine")
                                                       + f" (machine {v.get('machine', 0):.0f})" for k, v in idle.items()))
    cl = caps.get("cluster", [])
    if cl:
        # the edge's cost per viewer: slope of edge CPU against viewers per edge over the steps
        xs = [r["n"] / 3 for r in cl for i in range(3) if f"edge-{i}" in r["cpu"]]
        ys = [r["cpu"][f"edge-{i}"] for r in cl for i in range(3) if f"edge-{i}" in r["cpu"]]
        base = statistics.mean(idle.get("cluster-edges-idle", {}).get(f"edge-{i}", 0) for i in range(3)) if "cluster-edges-idle" in idle else 0
        if len(set(xs)) > 1:
            mx, my = statistics.mean(xs), statistics.mean(ys)
            slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
            L.append(f"\nPer-edge cost: {100 * slope:.1f} % of a core per 100 viewers (slope over the steps; an idle edge {base:.1f} %). "
                     "Per step, edge CPU per 100 of its viewers: " +
                     ", ".join(f"{r['n'] // 3}/edge: {statistics.mean(r['cpu'].get(f'edge-{i}', 0) for i in range(3)) / (r['n'] / 300):.1f} %" for r in cl))
        comp_steps = [r["cpu"].get("compute") for r in cl if "compute" in r["cpu"]]
        L.append(f"\nCompute CPU %: no edges {idle.get('compute-no-edges', {}).get('compute', float('nan')):.1f}, "
                 f"3 idle edges {idle.get('cluster-edges-idle', {}).get('compute', float('nan')):.1f}, "
                 f"with viewers (per step) {', '.join(f'{x:.1f}' for x in comp_steps)}; "
                 "nats-server with viewers " + ", ".join("%.1f" % r["cpu"].get("nats-0", float("nan")) for r in cl) + ".")
    L.append("")

re_ = [j for j in js("rec-edge.*.json") if "kill_to_first_frame_ms" in j]; rc = js("rec-compute.*.json"); rn = js("rec-nats.*.gap.json"); rl = js("rec-nats.*.load.json")
rl = [j for j in rl if "latency_ms" in j]
if re_ or rc or rn:
    L += ["## c. Recovery\n", "| what | median | reps |", "|---|---|---|"]
    if re_:
        L.append(f"| edge kill -9 → restarted on its port → first frame of a fresh handcast-view | {med([j['kill_to_first_frame_ms'] for j in re_]):.0f} ms | "
                 + ", ".join(f"{j['kill_to_first_frame_ms']} ms ({j['failed_tries']} failed tries)" for j in re_) + " |")
    if rn:
        L.append(f"| 1 of 3 NATS nodes kill -9 (the compute's): longest gap between frames at a viewer on the edge | {med([j['max_gap_ms'] for j in rn]):.0f} ms | "
                 + ", ".join(f"{j['max_gap_ms']} ms at {j['max_gap_at_s']} s (kill at {j.get('kill_at_s')} s), {j['frames']} frames/{j['seconds']:.0f} s, {j['sequence_skipped']} sequence numbers skipped {j.get('skips')}"
                             f" (compute on {j['compute_on'].rsplit(':', 1)[-1]}, edge on {j['edge_on'].rsplit(':', 1)[-1]})" for j in rn) + " |")
    if rl:
        L.append(f"| same, 10 handcast-load viewers: latency max / frames received vs expected | {med([j['latency_ms']['max'] for j in rl]):.0f} ms | "
                 + ", ".join(f"max {j['latency_ms']['max']:.0f} ms, {j['frames_received']} of {j['viewers'] * j['stream_fps'] * j['seconds']:.0f}, {j['frames_dropped']} dropped"
                             for j in rl) + " |")
    if rc:
        L.append(f"| compute kill -9 → its streams gone from the edge's /api/streams (--node-timeout 2) | {med([j['kill_to_removed_ms'] for j in rc]):.0f} ms | "
                 + ", ".join(f"{j['kill_to_removed_ms']} ms" for j in rc) + " |")
text = "\n".join(L) + "\n"
open(f"{out}/summary.md", "w").write(text)
print(text)
EOF
