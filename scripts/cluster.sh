#!/usr/bin/env bash
# A local handcast cluster on loopback (docs/cluster.md): a 3-node NATS cluster
# (configs/cluster/nats-{1,2,3}.conf), two compute nodes and three edge nodes.
#
#   scripts/cluster.sh            start it, print the viewer and metrics URLs, wait for Ctrl-C
#   scripts/cluster.sh --check    start it, check every edge lists the streams of both compute
#                                 nodes and delivers frames of each, print PASS/FAIL, stop
#                                 (CHECK=1 does the same)
#
#   c1   --role compute, the embedded default streams: hand, finger
#   c2   --role compute, configs/cluster/compute-b.json: hand-b, finger-b
#   e1-3 --role edge, viewers on http://127.0.0.1:BASE_PORT+0..2/ (TCP on BASE_PORT+3..5)
# Every handcast node is given all three NATS URLs (the NATS client picks one at random), so it fails over
# to another NATS node when its own goes away. NATS wants a user (configs/cluster/accounts.conf):
# each compute node its own ("compute-c1", "compute-c2": its node's subjects only), edges "edge"
# (subscribe and requests only); the passwords are random per run unless set
# (HANDCAST_NATS_C1_PASSWORD, HANDCAST_NATS_C2_PASSWORD, HANDCAST_NATS_EDGE_PASSWORD).
# Everything on NATS is TLS: the script makes a test CA and a certificate per NATS node with
# openssl (LOG_DIR/tls, tests/integration/make_test_certificates.sh); the routes between the NATS
# nodes are mutual TLS, and the handcast nodes connect with tls:// URLs and --nats-ca.
#
# Environment:
#   BUILD_DIR   a build with server/app/handcast-server to use as it is (default: the release
#               build, built or brought up to date first, as scripts/demo.sh does)
#   LOG_DIR     one log per process (default out/cluster)
#   BASE_PORT   edges' first HTTP port (default 8090); compute nodes use BASE_PORT+10..13
#   NATS_PORT   the NATS nodes' first client port (default 4222, as in the configs: routes
#               NATS_PORT+2000.., monitoring NATS_PORT+4000..; another value overrides the
#               configs' ports on the nats-server command line)
#   NODE_TIMEOUT  the edges' --node-timeout in seconds (default: the server's, 2)
#   NATS_TLS_DIR  certificates to use instead of making new ones: ca.crt, and nats-1.crt/.key,
#               nats-2.crt/.key, nats-3.crt/.key (each for 127.0.0.1, serverAuth and clientAuth)
set -euo pipefail
cd "$(dirname "$0")/.."

check=${CHECK:-0}
for a in "$@"; do
  case $a in
    --check) check=1 ;;
    -h | --help) sed -n '2,32p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "cluster.sh: unknown argument $a (try --help)" >&2; exit 2 ;;
  esac
done
[[ $check == 0 || $check == 1 ]] || check=1

if [[ -n ${BUILD_DIR:-} ]]; then
  build=$BUILD_DIR
else
  # As scripts/demo.sh: the release build, brought up to date (a no-op when it is).
  cmake --preset release >/dev/null
  cmake --build --preset release -j "$(nproc)" --target handcast-server handcast-view >/dev/null
  build=build/release
fi
server_bin=$build/server/app/handcast-server
view_bin=$build/clients/cli/handcast-view
log_dir=${LOG_DIR:-out/cluster}
base=${BASE_PORT:-8090}
nats_port=${NATS_PORT:-4222}
conf=configs/cluster

die() { echo "cluster.sh: $*" >&2; exit 1; }
nats_bin=$(command -v nats-server || true)
[[ -n $nats_bin ]] || die "nats-server not found: run scripts/setup.sh (it installs Debian's nats-server)"
[[ -x $server_bin ]] || die "no handcast-server at $server_bin: run scripts/setup.sh, then build (cmake --preset release && cmake --build --preset release), or set BUILD_DIR to a build that has it"
[[ $check == 0 || -x $view_bin ]] || die "no handcast-view at $view_bin (needed by --check): build it, or set BUILD_DIR"
command -v curl >/dev/null || die "curl not found: run scripts/setup.sh"
command -v python3 >/dev/null || die "python3 not found (used to read /api/streams)"
command -v openssl >/dev/null || die "openssl not found (it makes the NATS nodes' certificates): run scripts/setup.sh"
for f in "$conf"/nats-{1,2,3}.conf "$conf"/compute-b.json; do [[ -f $f ]] || die "missing $f"; done
mkdir -p "$log_dir"

port_busy() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
nats_client=() nats_route=() nats_http=()
for i in 0 1 2; do
  nats_client+=($((nats_port + i))) nats_route+=($((nats_port + 2000 + i))) nats_http+=($((nats_port + 4000 + i)))
done
edge_http=($base $((base + 1)) $((base + 2))) edge_tcp=($((base + 3)) $((base + 4)) $((base + 5)))
compute_http=($((base + 10)) $((base + 12))) compute_tcp=($((base + 11)) $((base + 13)))
for p in "${nats_client[@]}" "${nats_route[@]}" "${nats_http[@]}" "${edge_http[@]}" "${edge_tcp[@]}" \
  "${compute_http[@]}" "${compute_tcp[@]}"; do
  port_busy "$p" && die "port $p on 127.0.0.1 is in use (another cluster.sh? set BASE_PORT / NATS_PORT to move)"
done

pids=() names=()
stopping=0
stop_all() {
  [[ $stopping == 1 ]] && return
  stopping=1
  # The handcast nodes first (edges, then compute nodes, which announce their goodbye on NATS),
  # NATS last.
  stop_some() {  # a pattern of names
    local i alive
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
      [[ ${names[i]} == $1 ]] && kill -TERM "${pids[i]}" 2>/dev/null
    done
    for _ in $(seq 50); do
      alive=0
      for i in "${!pids[@]}"; do [[ ${names[i]} == $1 ]] && kill -0 "${pids[i]}" 2>/dev/null && alive=1; done
      [[ $alive == 0 ]] && return
      sleep 0.1
    done
    for i in "${!pids[@]}"; do
      if [[ ${names[i]} == $1 ]] && kill -0 "${pids[i]}" 2>/dev/null; then
        echo "cluster.sh: ${names[i]} (pid ${pids[i]}) did not stop in 5 s, killing it" >&2
        kill -KILL "${pids[i]}" 2>/dev/null
      fi
    done
  }
  stop_some '[ce][0-9]*' || true
  stop_some 'nats-*' || true
  wait 2>/dev/null || true
}
trap stop_all EXIT
trap 'echo; echo "cluster.sh: stopping"; exit 130' INT
trap 'echo "cluster.sh: stopping"; exit 143' TERM

start() {  # name, then the command; output to $log_dir/name.log
  local name=$1
  shift
  "$@" >"$log_dir/$name.log" 2>&1 &
  pids+=($!) names+=("$name")
}

wait_for() {  # what, seconds, pid, command...: retries the command every 0.1 s
  local what=$1 secs=$2 pid=$3
  shift 3
  local n=$((secs * 10))
  for _ in $(seq "$n"); do
    "$@" >/dev/null 2>&1 && return 0
    kill -0 "$pid" 2>/dev/null || die "$what exited; its log: $log_dir/$what.log: $(tail -3 "$log_dir/$what.log" 2>/dev/null | tr '\n' ' ')"
    sleep 0.1
  done
  die "$what not ready after ${secs} s; its log: $log_dir/$what.log"
}

# NATS: the configs as they are, or with their ports moved by NATS_PORT. accounts.conf reads the
# passwords from the environment, nats-N.conf its certificate (HANDCAST_NATS_TLS_*).
if [[ -n ${NATS_TLS_DIR:-} ]]; then
  tls_dir=$NATS_TLS_DIR
else
  tls_dir=$log_dir/tls
  rm -rf "$tls_dir"
  mkdir -p "$tls_dir"
  tests/integration/make_test_certificates.sh "$tls_dir" nats-1 nats-2 nats-3 >/dev/null ||
    die "could not make the NATS certificates in $tls_dir"
fi
tls_dir=$(cd "$tls_dir" && pwd)
for f in ca.crt nats-{1,2,3}.crt nats-{1,2,3}.key; do [[ -f $tls_dir/$f ]] || die "missing $tls_dir/$f"; done
export HANDCAST_NATS_C1_PASSWORD=${HANDCAST_NATS_C1_PASSWORD:-pw$(openssl rand -hex 16)}
export HANDCAST_NATS_C2_PASSWORD=${HANDCAST_NATS_C2_PASSWORD:-pw$(openssl rand -hex 16)}
export HANDCAST_NATS_EDGE_PASSWORD=${HANDCAST_NATS_EDGE_PASSWORD:-pw$(openssl rand -hex 16)}
urls=() c1_urls=() c2_urls=() edge_urls=()
for i in 0 1 2; do
  urls+=("tls://127.0.0.1:${nats_client[i]}")
  c1_urls+=("tls://compute-c1:$HANDCAST_NATS_C1_PASSWORD@127.0.0.1:${nats_client[i]}")
  c2_urls+=("tls://compute-c2:$HANDCAST_NATS_C2_PASSWORD@127.0.0.1:${nats_client[i]}")
  edge_urls+=("tls://edge:$HANDCAST_NATS_EDGE_PASSWORD@127.0.0.1:${nats_client[i]}")
done
for i in 0 1 2; do
  args=(-c "$conf/nats-$((i + 1)).conf")
  if [[ $nats_port != 4222 ]]; then
    routes=()
    for j in 0 1 2; do [[ $j != "$i" ]] && routes+=("nats-route://127.0.0.1:${nats_route[j]}"); done
    args+=(-a 127.0.0.1 -p "${nats_client[i]}" -m "${nats_http[i]}" --cluster "nats://127.0.0.1:${nats_route[i]}"
      --routes "$(IFS=,; echo "${routes[*]}")")
  fi
  start "nats-$((i + 1))" env HANDCAST_NATS_TLS_CERT="$tls_dir/nats-$((i + 1)).crt" \
    HANDCAST_NATS_TLS_KEY="$tls_dir/nats-$((i + 1)).key" HANDCAST_NATS_TLS_CA="$tls_dir/ca.crt" \
    "$nats_bin" "${args[@]}"
done
for i in 0 1 2; do
  wait_for "nats-$((i + 1))" 10 "${pids[i]}" curl -fsS "http://127.0.0.1:${nats_http[i]}/healthz"
done
# The routes (TLS, or none): each node sees the other two.
for i in 0 1 2; do
  wait_for "nats-$((i + 1))" 10 "${pids[i]}" sh -c \
    "curl -fsS http://127.0.0.1:${nats_http[i]}/routez | python3 -c 'import json,sys; sys.exit(json.load(sys.stdin)[\"num_routes\"] < 2)'"
done

timeout_args=()
[[ -n ${NODE_TIMEOUT:-} ]] && timeout_args=(--node-timeout "$NODE_TIMEOUT")
nats_ca=(--nats-ca "$tls_dir/ca.crt")
start c1 "$server_bin" --role compute --nats "$(IFS=,; echo "${c1_urls[*]}")" "${nats_ca[@]}" --node-name c1 --port "${compute_http[0]}" --tcp-port "${compute_tcp[0]}"
start c2 "$server_bin" --role compute --nats "$(IFS=,; echo "${c2_urls[*]}")" "${nats_ca[@]}" --node-name c2 --config "$conf/compute-b.json" \
  --port "${compute_http[1]}" --tcp-port "${compute_tcp[1]}"
for i in 0 1 2; do
  # Each edge lists its own NATS node first (the NATS client shuffles the list all the same).
  mine=("${edge_urls[i]}")
  for j in 0 1 2; do [[ $j != "$i" ]] && mine+=("${edge_urls[j]}"); done
  # A page served by one edge may open its WebSocket on another (a viewer given every edge).
  origins=()
  for j in 0 1 2; do [[ $j != "$i" ]] && origins+=(--allow-origin "http://127.0.0.1:${edge_http[j]}"); done
  start "e$((i + 1))" "$server_bin" --role edge --nats "$(IFS=,; echo "${mine[*]}")" "${nats_ca[@]}" --node-name "e$((i + 1))" \
    --port "${edge_http[i]}" --tcp-port "${edge_tcp[i]}" "${origins[@]}" "${timeout_args[@]}"
done
ready() { grep -q "viewer at" "$log_dir/$1.log" && curl -fsS "http://127.0.0.1:$2/healthz"; }
wait_for c1 60 "${pids[3]}" ready c1 "${compute_http[0]}"
wait_for c2 60 "${pids[4]}" ready c2 "${compute_http[1]}"
for i in 0 1 2; do wait_for "e$((i + 1))" 20 "${pids[5 + i]}" ready "e$((i + 1))" "${edge_http[i]}"; done

# Every edge lists the streams of both compute nodes.
lists_both() {
  curl -fsS "http://127.0.0.1:$1/api/streams" | python3 -c '
import json, sys
nodes = {s.get("compute_node") for s in json.load(sys.stdin)["streams"]}
sys.exit(0 if {"c1", "c2"} <= nodes else 1)'
}
for i in 0 1 2; do wait_for "e$((i + 1))" 15 "${pids[5 + i]}" lists_both "${edge_http[i]}"; done

streams_of() {
  curl -fsS "http://127.0.0.1:$1/api/streams" | python3 -c '
import json, sys
print(", ".join("%s (%s)" % (s["name"], s["compute_node"]) for s in sorted(json.load(sys.stdin)["streams"], key=lambda s: s["name"])))'
}

if [[ $check == 1 ]]; then
  fail=0
  for i in 0 1 2; do
    e=e$((i + 1))
    if lists_both "${edge_http[i]}"; then
      echo "cluster.sh: $e lists $(streams_of "${edge_http[i]}")"
    else
      echo "cluster.sh: FAIL: $e does not list streams of both c1 and c2: $(streams_of "${edge_http[i]}")"
      fail=1
    fi
    # One stream of each compute node, over WebSocket and over TCP.
    for probe in "hand ws://127.0.0.1:${edge_http[i]}" "hand-b tcp://127.0.0.1:${edge_tcp[i]}"; do
      read -r stream url <<<"$probe"
      j=$log_dir/check-$e-$stream.json
      rm -f "$j"
      if "$view_bin" --url "$url" --stream "$stream" --lod 1 --seconds 1 --json "$j" >"$log_dir/check-$e-$stream.txt" 2>&1 &&
        python3 -c 'import json,sys; sys.exit(json.load(open(sys.argv[1]))["frames"] < 10)' "$j"; then
        echo "cluster.sh: $e $stream via $url: $(tail -1 "$log_dir/check-$e-$stream.txt")"
      else
        echo "cluster.sh: FAIL: $e $stream via $url: $(tail -1 "$log_dir/check-$e-$stream.txt")"
        fail=1
      fi
    done
  done
  # NATS refuses a client without a user, an edge posing as a compute node (an announcement), and
  # one compute node posing as the other (its announcement, its frames).
  nats_says() {  # USER PASSWORD SUBJECT: what the first NATS node answers a CONNECT and a PUB to SUBJECT
    python3 - "${nats_client[0]}" "$1" "$2" "$3" "$tls_dir/ca.crt" <<'PY'
import json, socket, ssl, sys
s = socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=3)
s.recv(4096)  # INFO, in plain text; then TLS (the node requires it), verified against the CA
s = ssl.create_default_context(cafile=sys.argv[5]).wrap_socket(s, server_hostname="127.0.0.1")
auth = {"user": sys.argv[2], "pass": sys.argv[3]} if sys.argv[2] else {}
s.sendall(("CONNECT %s\r\nPUB %s 0\r\n\r\nPING\r\n" % (json.dumps(dict(verbose=False, **auth)), sys.argv[4])).encode())
got = b""
try:
    while b"PONG" not in got and b"-ERR" not in got:
        chunk = s.recv(4096)
        if not chunk: break
        got += chunk
except socket.timeout:
    pass
print(got.decode(errors="replace").strip().splitlines()[0] if got else "(closed)")
PY
  }
  anonymous=$(nats_says "" "" handcast.c1.announce)
  if [[ $anonymous == *"Authorization Violation"* ]]; then
    echo "cluster.sh: NATS refuses a client without a user: $anonymous"
  else
    echo "cluster.sh: FAIL: NATS let a client without a user in: $anonymous"
    fail=1
  fi
  posing=$(nats_says edge "$HANDCAST_NATS_EDGE_PASSWORD" handcast.c1.announce)
  if [[ $posing == *"Permissions Violation"* ]]; then
    echo "cluster.sh: NATS refuses an edge announcing streams: $posing"
  else
    echo "cluster.sh: FAIL: an edge may announce streams: $posing"
    fail=1
  fi
  for subject in handcast.c2.announce handcast.c2.hand-b.1.frame; do
    posing=$(nats_says compute-c1 "$HANDCAST_NATS_C1_PASSWORD" "$subject")
    if [[ $posing == *"Permissions Violation"* ]]; then
      echo "cluster.sh: NATS refuses c1's user publishing $subject: $posing"
    else
      echo "cluster.sh: FAIL: c1's user may publish $subject: $posing"
      fail=1
    fi
  done
  # TLS only: a client in plain text is refused, and so is a route in plain text (the routes
  # up now are TLS, mutually verified against the test CA). NATS closes either without a word
  # to it; its log says why.
  plain=$(python3 - "${nats_client[0]}" <<'PY'
import socket, sys
s = socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=3)
got = s.recv(4096)  # INFO
s.sendall(b'CONNECT {"verbose":false}\r\nPING\r\n')
got = b""
try:
    while b"PONG" not in got:
        chunk = s.recv(4096)
        if not chunk: break
        got += chunk
except OSError:
    pass
print("taken (PONG)" if b"PONG" in got else "closed")
PY
  )
  logged() {  # LOG TEXT: the first line of LOG with TEXT, waiting up to 3 s for it
    local line=""
    for _ in $(seq 30); do
      line=$(grep -m1 "$2" "$1" || true)
      [[ -n $line ]] && break
      sleep 0.1
    done
    echo "${line#*- [cr]id:}"
  }
  refused=$(logged "$log_dir/nats-1.log" "cid:.* - TLS handshake error")
  if [[ $plain == closed && -n $refused ]]; then
    echo "cluster.sh: NATS refuses a client in plain text: $refused"
  else
    echo "cluster.sh: FAIL: NATS did not refuse a client in plain text: $plain (its log: $log_dir/nats-1.log)"
    fail=1
  fi
  python3 - "${nats_route[0]}" <<'PY' || true
import socket, sys
s = socket.create_connection(("127.0.0.1", int(sys.argv[1])), timeout=3)
s.sendall(b'CONNECT {"verbose":false,"name":"plain-route"}\r\nPING\r\n')
try:
    while s.recv(4096): pass
except OSError:
    pass
PY
  refused=$(logged "$log_dir/nats-1.log" "TLS route handshake error")
  if [[ -n $refused ]]; then
    echo "cluster.sh: nats-1 refuses a route in plain text: $refused"
  else
    echo "cluster.sh: FAIL: nats-1 did not refuse a route in plain text (its log: $log_dir/nats-1.log)"
    fail=1
  fi
  if [[ $fail == 0 ]]; then echo "cluster.sh: PASS"; else echo "cluster.sh: FAIL (logs in $log_dir)"; fi
  exit $fail
fi

echo
echo "handcast cluster up (logs in $log_dir):"
for i in 0 1 2; do
  echo "  viewer  e$((i + 1)): http://127.0.0.1:${edge_http[i]}/   (ws://127.0.0.1:${edge_http[i]}/ws, tcp://127.0.0.1:${edge_tcp[i]}; streams: $(streams_of "${edge_http[i]}"))"
done
ws_all="ws://127.0.0.1:${edge_http[0]}/ws,ws://127.0.0.1:${edge_http[1]}/ws,ws://127.0.0.1:${edge_http[2]}/ws"
echo "  viewer given all three edges (moves to the next when its edge goes): http://127.0.0.1:${edge_http[0]}/?ws=$ws_all"
for i in 0 1 2; do echo "  metrics e$((i + 1)): http://127.0.0.1:${edge_http[i]}/metrics"; done
echo "  metrics c1: http://127.0.0.1:${compute_http[0]}/metrics   (also a viewer: http://127.0.0.1:${compute_http[0]}/)"
echo "  metrics c2: http://127.0.0.1:${compute_http[1]}/metrics   (also a viewer: http://127.0.0.1:${compute_http[1]}/)"
for i in 0 1 2; do echo "  NATS nats-$((i + 1)): ${urls[i]} (CA $tls_dir/ca.crt)   (monitoring http://127.0.0.1:${nats_http[i]}/varz)"; done
echo "Ctrl-C stops everything."
# Waits for Ctrl-C or SIGTERM; a node that dies on its own is reported, the rest keep running.
reported=()
while true; do
  for i in "${!pids[@]}"; do
    if [[ -z ${reported[i]:-} ]] && ! kill -0 "${pids[i]}" 2>/dev/null; then
      echo "cluster.sh: ${names[i]} exited; its log: $log_dir/${names[i]}.log" >&2
      reported[i]=1
    fi
  done
  sleep 1 &
  wait $! || true
done
