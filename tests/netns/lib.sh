# shellcheck shell=bash disable=SC2034,SC2154  # sourced: the caller sets and reads these
# Shared by tests/netns/thin_link_test.sh, tests/netns/slow_consumer_test.sh and
# scripts/thin-link-bench.sh (sourced, bash): a real handcast-server and handcast-view, either on
# loopback or in two network namespaces joined by a veth pair whose server side is shaped by a
# token bucket (tc tbf), as a thin link's bottleneck would be.
#
#   hc_netns_up          namespaces hc-s-<pid> (server, 10.213.1.1) and hc-v-<pid> (viewer,
#                        10.213.1.2); returns 1 if this machine cannot, why in hc_netns_error
#   hc_shape RATE        the server's egress (frames to the viewer) at RATE (tc's units: 3mbit),
#                        burst HC_BURST (4kb: ≥ the MTU), queue HC_QUEUE_LATENCY (500ms); the
#                        other direction (acks) is not shaped
#   hc_server_start      the server, in the server namespace if there is one, else on loopback,
#                        on ports it picks; sets hc_tcp_url and hc_ws_url (hc_server_stop)
#   hc_view NAME ARGS... handcast-view --url <HC_URL or tcp> ARGS --json $hc_out/NAME.json, from
#                        the viewer namespace if there is one; its output in $hc_out/NAME.txt;
#                        returns its exit status (killed after its --seconds + 30 s)
#   hc_eval FILE NAME=EXPR...
#                        Python expressions over the summary JSON `j`, printed as shell
#                        assignments NAME='VALUE' to eval (floats with one decimal, n/a when the
#                        file or a key is missing); helpers: series_p99(j, t0, t1),
#                        series_frames(j, t0, t1), first_t(j, cond, t0)
#   hc_ok COND TEXT      "ok TEXT" when COND is True, else "FAIL TEXT", counted in hc_failures
#   hc_row NAME LINK LEVEL FLOW, hc_table: the summary table's lines
#   hc_cleanup           stops the server, deletes the namespaces (the caller traps it on EXIT)
#   hc_test_setup NAME OUT ARGS...
#                        a test script's start: its --server BIN / --view BIN / --out DIR
#                        (defaults: build/release's programs, OUT), the programs checked, the
#                        output folder made, hc_cleanup trapped on exit
#
# Needs: hc_server_bin, hc_view_bin, hc_out (a folder) set by the caller (or hc_test_setup);
# python3 (or $PYTHON).

# Debian's python3 first: a version manager's shim can take a second a call on a busy machine.
hc_py=${PYTHON:-$(command -v /usr/bin/python3 || command -v python3)}
hc_ns_server="" hc_ns_view="" hc_dev="" hc_netns_error="" hc_server_pid="" hc_tcp_url="" hc_ws_url=""
hc_server_ip=10.213.1.1 hc_view_ip=10.213.1.2
# The server and the viewer run ahead of a parallel build (a negative niceness, as root: these
# runs measure links and flow control, not a starved CPU); HC_NICE=0 turns it off.
hc_nice=${HC_NICE:--10}
[[ "$(id -u)" == 0 ]] || hc_nice=0
HC_BURST=${HC_BURST:-4kb}
HC_QUEUE_LATENCY=${HC_QUEUE_LATENCY:-500ms}

hc_server_stop() {
  if [[ -n "$hc_server_pid" ]]; then
    kill "$hc_server_pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$hc_server_pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$hc_server_pid" 2>/dev/null || true
    wait "$hc_server_pid" 2>/dev/null || true
    hc_server_pid=""
  fi
}

hc_cleanup() {
  hc_server_stop
  # Whatever of ours still runs in our namespaces (a viewer of an interrupted run); deleting a
  # namespace takes its end of the veth pair, and with it the other end.
  local ns p
  for ns in $hc_ns_view $hc_ns_server; do
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -9 "$p" 2>/dev/null || true; done
  done
  [[ -z "$hc_ns_view" ]] || ip netns del "$hc_ns_view" 2>/dev/null || true
  [[ -z "$hc_ns_server" ]] || ip netns del "$hc_ns_server" 2>/dev/null || true
  hc_ns_view="" hc_ns_server=""
}

hc_in_view() { if [[ -n "$hc_ns_view" ]]; then ip netns exec "$hc_ns_view" "$@"; else "$@"; fi; }

# Namespaces a run killed without its EXIT trap left behind (ctest's timeout kills outright):
# those named after a process that is gone, with what still runs in them (our servers).
hc_netns_stale() {
  local ns pid
  for ns in $(ip netns list 2>/dev/null | grep -oE '^hc-[sv]-[0-9]+'); do
    pid=${ns##*-}
    kill -0 "$pid" 2>/dev/null && continue
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -9 "$p" 2>/dev/null || true; done
    ip netns del "$ns" 2>/dev/null || true
  done
}

hc_netns_up() {
  local s=hc-s-$$ v=hc-v-$$ err
  hc_netns_stale
  if ! err=$(ip netns add "$s" 2>&1); then
    hc_netns_error="ip netns add: ${err:-failed} (needs root and network namespaces)"
    return 1
  fi
  hc_ns_server=$s
  hc_netns_error="ip netns add $v failed"
  ip netns add "$v" || return 1
  hc_ns_view=$v
  hc_dev=hcs$$
  hc_netns_error="ip link add ... type veth failed"
  ip link add "$hc_dev" netns "$s" type veth peer name hcv$$ netns "$v" || return 1
  ip -n "$s" addr add $hc_server_ip/24 dev "$hc_dev"
  ip -n "$v" addr add $hc_view_ip/24 dev hcv$$
  ip -n "$s" link set lo up
  ip -n "$v" link set lo up
  ip -n "$s" link set "$hc_dev" up
  ip -n "$v" link set hcv$$ up
  if ! err=$(ip netns exec "$s" tc qdisc add dev "$hc_dev" root tbf rate 100mbit burst "$HC_BURST" \
               latency "$HC_QUEUE_LATENCY" 2>&1); then
    hc_netns_error="tc qdisc add ... tbf: ${err:-failed}"
    return 1
  fi
}

hc_shape() {  # RATE, e.g. 3mbit
  ip netns exec "$hc_ns_server" tc qdisc change dev "$hc_dev" root tbf rate "$1" burst "$HC_BURST" \
    latency "$HC_QUEUE_LATENCY"
}

hc_server_start() {
  local bind=127.0.0.1 log=$hc_out/server.log
  [[ -z "$hc_ns_server" ]] || bind=$hc_server_ip
  # A simple command in the background, not a function: $! is then the server itself (ip netns
  # exec and nice exec it), which hc_server_stop stops; a function's subshell would leave it.
  local args=(--bind "$bind" --port 0 --tcp-port 0 --log-level info)
  # A private network namespace, not the internet: plain text is what these tests measure.
  [[ -z "$hc_ns_server" ]] || args+=(--allow-insecure)
  if [[ -n "$hc_ns_server" ]]; then
    ip netns exec "$hc_ns_server" nice -n "$hc_nice" "$hc_server_bin" "${args[@]}" >"$log" 2>&1 &
  else
    nice -n "$hc_nice" "$hc_server_bin" "${args[@]}" >"$log" 2>&1 &
  fi
  hc_server_pid=$!
  local deadline=$((SECONDS + 60))
  while ((SECONDS < deadline)) && ! grep -q "viewer at" "$log" 2>/dev/null; do
    if ! kill -0 "$hc_server_pid" 2>/dev/null; then
      echo "handcast-server did not start:" >&2
      tail -5 "$log" >&2
      hc_server_pid=""
      return 1
    fi
    sleep 0.2
  done
  # "viewer at http://A:P/  (WebSocket ws://A:P/ws, TCP tcp://A:Q)"
  hc_tcp_url=$(grep -o 'TCP tcp://[^)]*' "$log" | head -1 | cut -d' ' -f2)
  hc_ws_url=$(grep -o 'WebSocket ws://[^/]*' "$log" | head -1 | cut -d' ' -f2)
  if [[ -z "$hc_tcp_url" ]]; then
    echo "handcast-server did not listen within 60 s" >&2
    return 1
  fi
}

hc_view() {  # NAME, then handcast-view arguments (with --seconds S)
  local name=$1 seconds=30 prev=""
  shift
  for a in "$@"; do
    [[ "$prev" != --seconds ]] || seconds=${a%.*}
    prev=$a
  done
  rm -f "$hc_out/$name.json"
  hc_in_view timeout -k 5 $((seconds + 30)) nice -n "$hc_nice" "$hc_view_bin" --url "${HC_URL:-$hc_tcp_url}" \
    --stream "${HC_STREAM:-hand}" --json "$hc_out/$name.json" "$@" >"$hc_out/$name.txt" 2>&1
}

hc_eval() {  # FILE, then NAME=EXPR...
  "$hc_py" - "$@" <<'EOF'
import json, sys
try:
    j = json.load(open(sys.argv[1]))
except (OSError, ValueError):
    j = None
def seconds(j, t0, t1):
    """The per-second entries of seconds_series with t0 <= t < t1 (t: from the start)."""
    return [s for s in (j or {}).get("seconds_series", []) if t0 <= s["t"] < t1]
def series_p99(j, t0, t1):
    """The highest per-second p99 over [t0, t1): with ≤ 100 frames in the span, that is the
    span's own p99 (its top latency or two); with more, an upper bound of it."""
    v = [s["latency_p99_ms"] for s in seconds(j, t0, t1) if s["frames"] > 0]
    return max(v) if v else float("nan")
def series_frames(j, t0, t1):
    return sum(s["frames"] for s in seconds(j, t0, t1))
def first_t(j, cond, t0=0):
    """The first second t >= t0 from which cond(entry) holds for every later one (else None)."""
    s = seconds(j, t0, 1e9)
    for i in range(len(s)):
        if all(cond(e) for e in s[i:]):
            return s[i]["t"]
    return None
for arg in sys.argv[2:]:
    name, expr = arg.split("=", 1)
    try:
        v = eval(expr)
    except Exception:  # a missing file or key: n/a, and a check on it fails
        v = "n/a"
    v = f"{v:.1f}" if isinstance(v, float) else str(v)
    print(f"{name}='{v}'")
EOF
}

# hc_ok COND TEXT: COND as hc_eval printed it (True passes).
hc_failures=0
hc_ok() {
  if [[ "$1" == True ]]; then
    printf '  ok    %s\n' "$2"
  else
    printf '  FAIL  %s\n' "$2"
    hc_failures=$((hc_failures + 1))
  fi
}

# hc_row NAME LINK LEVEL FLOW: one line of the summary table (hc_table prints them) from
# $hc_out/NAME.json: fps, latency p50 / p99 / max (after the warm-up), the level at the end and
# how often it changed, bytes per frame.
hc_rows=()
hc_fmt='| %-10s | %-9s | %-5s | %-6s | %5s | %7s | %7s | %7s | %5s | %4s | %7s |\n'
hc_row() {
  local fps p50 p99 max lod chg bpf
  eval "$(hc_eval "$hc_out/$1.json" fps='j["fps"]' p50='j["latency_ms"]["p50"]' \
    p99='j["latency_ms"]["p99"]' max='j["latency_ms"]["max"]' lod='j["lod_final"]' \
    chg='j["lod_switches"]' bpf='round(j["bytes_per_frame"])')"
  # shellcheck disable=SC2059
  hc_rows+=("$(printf "$hc_fmt" "$1" "$2" "$3" "$4" "$fps" "$p50" "$p99" "$max" "$lod" "$chg" "$bpf")")
}
hc_table() {
  # shellcheck disable=SC2059
  printf "$hc_fmt" run link level flow fps "p50 ms" "p99 ms" "max ms" final chg B/frame
  echo "|------------|-----------|-------|--------|-------|---------|---------|---------|-------|------|---------|"
  printf '%s\n' "${hc_rows[@]}"
}

hc_test_setup() {  # NAME, the default output folder, then the script's arguments
  local name=$1
  hc_out=$2
  shift 2
  local top
  top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
  hc_server_bin=$top/build/release/server/app/handcast-server
  hc_view_bin=$top/build/release/clients/cli/handcast-view
  while (($#)); do
    case $1 in
      --server) hc_server_bin=$2; shift 2 ;;
      --view) hc_view_bin=$2; shift 2 ;;
      --out) hc_out=$2; shift 2 ;;
      *) echo "usage: $0 [--server BIN] [--view BIN] [--out DIR]" >&2; exit 2 ;;
    esac
  done
  local b
  for b in "$hc_server_bin" "$hc_view_bin"; do
    [[ -x "$b" ]] || { echo "$name: $b is not built" >&2; exit 1; }
  done
  mkdir -p "$hc_out"
  trap hc_cleanup EXIT
  trap 'exit 130' INT TERM
}
