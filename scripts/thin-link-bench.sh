#!/usr/bin/env bash
# Thin links: handcast-server in one network namespace, handcast-view in another, a veth pair
# between them whose server side is a token bucket (tc tbf, burst 4kb, queue up to 500 ms), as
# tests/netns/thin_link_test.sh sets up (tests/netns/lib.sh). Needs root.
#
#   scripts/thin-link-bench.sh [OUT_DIR]   (default out/thin-link-bench; BUILD_DIR to use another
#                                           build, else build/release is built first)
#
# Runs, one viewer of stream `hand` over raw TCP each:
#   grid: links LINKS (default "1 3 8 30" Mbit/s) × levels 0, 1, 2 and auto, with acks, and
#         level 2 without acks (--no-ack: the old behaviour, a client without flow control);
#         each cell one run of CELL_SECONDS (default 14), the first WARMUP (default 4) left out;
#   step: one auto run of STEP_SECONDS (default 25) that starts at 30 Mbit/s and drops to
#         3 Mbit/s at STEP_AT (default 12 s) (`tc qdisc change` during the run); from the
#         viewer's per-second figures: the p99 over the 2 s after the drop, and how long after it
#         the level settled (held to the end) and the per-second p99 went back under 60 ms (and
#         stayed).
# Every run has a server of its own, started afresh (FRESH_SERVER=0: one server for all, as a
# server in use, whose levels' cached keyframes are then older than a new viewer's frames).
# SECTIONS="grid step" runs some (SECTIONS=table: none, the table again from OUT_DIR's files).
# Each run writes OUT_DIR/<name>.json and .txt; the table goes to OUT_DIR/summary.md. About 6 minutes with the defaults. As root the server and viewer run at
# niceness -10 (HC_NICE=0: not), ahead of a parallel build.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
hc_out=${1:-out/thin-link-bench}
build=${BUILD_DIR:-build/release}
links=${LINKS:-1 3 8 30}
cell_seconds=${CELL_SECONDS:-14}
warmup=${WARMUP:-4}
step_seconds=${STEP_SECONDS:-25}
step_at=${STEP_AT:-12}
want() { [[ " ${SECTIONS:-grid step} " == *" $1 "* ]]; }
mkdir -p "$hc_out"
if [[ -z "${BUILD_DIR:-}" ]]; then
  cmake --preset release >/dev/null
  cmake --build --preset release -j "$(nproc)" --target handcast-server handcast-view >/dev/null
fi
hc_server_bin=$build/server/app/handcast-server
hc_view_bin=$build/clients/cli/handcast-view
# shellcheck source=tests/netns/lib.sh
source "$root/tests/netns/lib.sh"
trap hc_cleanup EXIT
trap 'exit 130' INT TERM
if want grid || want step; then
  hc_netns_up || { echo "thin-link-bench: needs network namespaces and tc tbf (root): $hc_netns_error" >&2; exit 1; }
fi
! want grid || rm -f "$hc_out"/grid-*
! want step || rm -f "$hc_out"/step.*
fresh=${FRESH_SERVER:-1}
rate=100mbit
shape() { rate=$1; hc_shape "$1"; }
server() {  # a server for the next run: a fresh one, or the one already running
  if ! ip -n "$hc_ns_server" link show "$hc_dev" >/dev/null 2>&1; then
    # Not ours to lose, but it happens on a shared machine: said, and set up again.
    echo "thin-link-bench: the namespaces are gone ($(date +%T)); setting them up again" >&2
    hc_cleanup
    hc_netns_up || { echo "thin-link-bench: $hc_netns_error" >&2; exit 1; }
    hc_shape "$rate"
  fi
  [[ "$fresh" == 1 ]] && hc_server_stop
  [[ -n "$hc_server_pid" ]] || hc_server_start
}

run() {  # name, then handcast-view arguments
  local name=$1
  shift
  server
  hc_view "$name" "$@" || echo "thin-link-bench: $name: $(tail -1 "$hc_out/$name.txt")" >&2
  printf '  %-14s %s\n' "$name" "$(grep -h 'handcast-view:' "$hc_out/$name.txt" | tail -1)"
  sleep 1  # the link's queue drains
}

if want grid; then
  for mbit in $links; do
    echo "link $mbit Mbit/s"
    shape "${mbit}mbit"
    sleep 1
    for lod in 0 1 2 auto; do
      run "grid-$mbit-$lod" --lod "$lod" --seconds "$cell_seconds" --warmup "$warmup"
    done
    run "grid-$mbit-noack" --lod 2 --no-ack --seconds "$cell_seconds" --warmup "$warmup"
  done
fi

if want step; then
  echo "step: auto, 30 Mbit/s, then 3 Mbit/s from t = $step_at s"
  shape 30mbit
  server
  sleep 1
  t0=$(date +%s.%N)
  hc_view step --lod auto --seconds "$step_seconds" --warmup "$warmup" &
  view_pid=$!
  sleep "$step_at"
  shape 3mbit
  t1=$(date +%s.%N)
  wait "$view_pid" || echo "thin-link-bench: step: $(tail -1 "$hc_out/step.txt")" >&2
  "$hc_py" -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$t0" "$t1" >"$hc_out/step.at"
  printf '  %-14s %s\n' step "$(grep -h 'handcast-view:' "$hc_out/step.txt" | tail -1)"
fi

if want grid || want step; then  # when and with what the runs were made, for the table
  "$hc_py" - "$hc_server_bin" "$hc_view_bin" >"$hc_out/runs.meta" <<'EOF'
import os, sys, time
built = ", ".join(f"{os.path.basename(b)} built {time.strftime('%Y-%m-%d %H:%M', time.localtime(os.path.getmtime(b)))}"
                  for b in sys.argv[1:3])
print(f"Runs ending {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, load average "
      f"{os.getloadavg()[0]:.1f} at the end, niceness {os.environ.get('HC_NICE', '-10')}; {built}.")
EOF
fi

"$hc_py" - "$hc_out" "$links" "$cell_seconds" "$warmup" "$step_seconds" "$fresh" <<'EOF'
import json, math, os, sys
out, links, cell, warm, step_s = sys.argv[1], sys.argv[2].split(), sys.argv[3], sys.argv[4], sys.argv[5]
fresh = sys.argv[6] == "1"
def load(name):
    try:
        return json.load(open(f"{out}/{name}.json"))
    except (OSError, ValueError):
        return None
def f1(v):
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.1f}"
lines = []
if any(load(f"grid-{m}-0") for m in links):
    lines += [f"Each cell: one viewer of `hand` over raw TCP for {cell} s, the first {warm} s left out, "
              + ("each on a fresh server" if fresh else "all on one server, in the table's order")
              + "; link: tc tbf rate R burst 4kb latency 500ms on the server's side.", "",
              "| link | level | flow | fps | latency p50 ms | p99 ms | lod_final (changes) | bytes/frame |",
              "|---|---|---|---|---|---|---|---|"]
    for m in links:
        for mode in ("0", "1", "2", "auto", "noack"):
            j = load(f"grid-{m}-{mode}")
            level = "2" if mode == "noack" else mode
            flow = "no acks (old)" if mode == "noack" else "acks"
            if not j:
                lines.append(f"| {m} Mbit/s | {level} | {flow} | failed | | | | |")
                continue
            lat = j["latency_ms"]
            lines.append(f"| {m} Mbit/s | {level} | {flow} | {j['fps']:.1f} | {lat['p50']:.1f} | {lat['p99']:.1f} | "
                         f"{j['lod_final']} ({j['lod_switches']}) | {j['bytes_per_frame']:.0f} |")
j = load("step")
if j:
    at = float(open(f"{out}/step.at").read())
    s = j["seconds_series"]
    d = int(at)
    after = [e["latency_p99_ms"] for e in s if d <= e["t"] < d + 2 and e["frames"] > 0]
    def settled(cond):
        tail = [e for e in s if e["t"] >= d]
        for i in range(len(tail)):
            if all(cond(e) for e in tail[i:]):
                return tail[i]["t"] - at
        return None
    final = j["lod_final"]
    lvl = settled(lambda e: e["lod"] == final)
    ok = settled(lambda e: e["lod"] == final and e["frames"] > 0 and e["latency_p99_ms"] < 60)
    before = [e for e in s if e["t"] < d]
    lines += ["", f"Step change, one auto run of {step_s} s: 30 Mbit/s, then 3 Mbit/s from t = {at:.1f} s "
              "(`tc qdisc change` during the run).", "",
              "| level before the drop | p99 in the 2 s after the drop | level settled after¹ | per-second p99 < 60 ms after | lod_final (changes) |",
              "|---|---|---|---|---|",
              f"| {before[-1]['lod'] if before else '–'} | {f1(max(after) if after else None)} ms | "
              f"{f1(lvl)} s | {f1(ok) + ' s' if ok is not None else 'not within the run'} | {final} ({j['lod_switches']}) |",
              "", "¹ by the per-second level, each second's last frame's: a probe up and back within one "
              "second shows only in the changes and the p99.",
              "", "Per second after the drop (t from the viewer's start: level, frames, p99 ms): " +
              ", ".join(f"{e['t']}: {e['lod']}/{e['frames']}/{e['latency_p99_ms']:.0f}" for e in s if e["t"] >= d - 1)]
if os.path.exists(f"{out}/runs.meta"):
    lines += ["", open(f"{out}/runs.meta").read().strip()]
text = "\n".join(lines) + "\n"
open(f"{out}/summary.md", "w").write(text)
print(text)
EOF
