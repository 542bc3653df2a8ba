#!/usr/bin/env bash
# shellcheck disable=SC2154  # the checks' variables: assigned by eval "$(hc_eval ...)"
# A thin link: the real handcast-server in one network namespace, handcast-view in another,
# joined by a veth pair whose server side is a token-bucket bottleneck
# (tc qdisc ... tbf rate R burst 4kb latency 500ms: a queue of up to half a second, as a real
# bottleneck's). What PROTOCOL.md section 7 promises there (flow control, adaptive level), in
# this order, on one server:
#
#   (a) level 2 (18514 vertices, ~40 kB a frame, ~18 Mbit/s at 60 Hz) over 3 Mbit/s, with acks:
#       latency p99 ≤ 450 ms over 16 s after a 3 s warm-up (goal 300), and no growth: the last
#       5 s's p99 ≤ 1.5 × the first 5 s's + 50 ms; the server narrowed the subscription to one
#       frame in flight (its /metrics: session/frame_window.h);
#   (b) auto over 3 Mbit/s: after a 4 s warm-up, ≥ 54 fps and p99 ≤ 100 ms (goal 57 fps, 60 ms);
#   (c) auto over 30 Mbit/s: at level 2 at the end of 12 s — after (a) and (b), so on a server
#       that has served every level before, as one in use has;
#   (d) for contrast, printed not asserted: level 2 over 3 Mbit/s without acks (--no-ack, a
#       client without flow control: the link's queue and the socket buffers fill).
#
#   tests/netns/thin_link_test.sh [--server BIN] [--view BIN] [--out DIR]
#
# Defaults: build/release's programs, out/thin-link-test. About 65 s. Needs root (network
# namespaces, tc); without them it prints why and exits 77 (ctest: skipped). Latencies are the
# viewer's: sample capture on the server → decoded in the viewer, on this host's clock as the
# viewer corrects it by its PING offset estimate (the PONGs queue behind frames on the shaped
# link, so that estimate can make the figures lower by up to half the queueing delay).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=tests/netns/lib.sh
source "$root/tests/netns/lib.sh"
hc_test_setup thin_link "$root/out/thin-link-test" "$@"

if ! hc_netns_up; then
  echo "thin_link: skipped: needs network namespaces and tc tbf (root): $hc_netns_error"
  exit 77
fi
hc_server_start

echo "(a) level 2 over 3 Mbit/s with acks: bounded latency that does not grow"
hc_shape 3mbit
hc_view lod2-3 --lod 2 --seconds 19 --warmup 3 || echo "  handcast-view: $(tail -1 "$hc_out/lod2-3.txt")"
hc_row lod2-3 "3 Mbit/s" 2 acks
eval "$(hc_eval "$hc_out/lod2-3.json" p99='j["latency_ms"]["p99"]' fps='j["fps"]' \
  ok_p99='j["latency_ms"]["p99"] <= 450 and j["seconds"] - j["warmup_seconds"] >= 15' \
  first='series_p99(j, 3, 8)' last='series_p99(j, 14, 19)' \
  ok_growth='series_p99(j, 14, 19) <= 1.5 * series_p99(j, 3, 8) + 50' ok_fps='j["fps"] >= 5')"
hc_ok "$ok_p99" "latency p99 $p99 ms ≤ 450 ms over ≥ 15 s"
hc_ok "$ok_growth" "no growth: p99 of t = 14-19 s $last ms ≤ 1.5 × p99 of t = 3-8 s $first ms + 50 ms"
hc_ok "$ok_fps" "frames keep coming: $fps fps ≥ 5 (the link carries ~9)"
narrowed=$(hc_in_view "$hc_py" - "http://${hc_ws_url#ws://}/metrics" <<'EOF'
import re, sys, urllib.request
text = urllib.request.urlopen(sys.argv[1], timeout=10).read().decode()
m = re.search(r'^handcast_frame_window_changes_total\{direction="narrowed"\} (\d+)', text, re.M)
print(m.group(1) if m else "none")
EOF
) || narrowed="unreadable"
[[ "$narrowed" =~ ^[0-9]+$ && "$narrowed" -ge 1 ]] && ok_narrow=True || ok_narrow=False
hc_ok "$ok_narrow" "the window was narrowed to one frame (handcast_frame_window_changes_total narrowed: $narrowed)"

echo "(b) auto over 3 Mbit/s: full rate at a level the link carries, low latency"
hc_view auto-3 --lod auto --seconds 14 --warmup 4 || echo "  handcast-view: $(tail -1 "$hc_out/auto-3.txt")"
hc_row auto-3 "3 Mbit/s" auto acks
eval "$(hc_eval "$hc_out/auto-3.json" p99='j["latency_ms"]["p99"]' fps='j["fps"]' \
  ok_fps='j["fps"] >= 54' ok_p99='j["latency_ms"]["p99"] <= 100' \
  levels='"/".join(str(s["lod"]) for s in j["seconds_series"])')"
hc_ok "$ok_fps" "$fps fps ≥ 54 after 4 s"
hc_ok "$ok_p99" "latency p99 $p99 ms ≤ 100 ms after 4 s (level each second: $levels)"

# After (a) and (b) the server has served every level, as a server in use has: a level's
# cached keyframe may then be older than the viewer's last frames (PROTOCOL.md section 5,
# from_keyframe), which the level choice must take in its stride.
echo "(c) auto over 30 Mbit/s: level 2 within 12 s"
hc_shape 30mbit
sleep 1
hc_view auto-30 --lod auto --seconds 12 --warmup 4 || echo "  handcast-view: $(tail -1 "$hc_out/auto-30.txt")"
hc_row auto-30 "30 Mbit/s" auto acks
eval "$(hc_eval "$hc_out/auto-30.json" ok='j["lod_final"] == 2' \
  at='first_t(j, lambda s: s["lod"] == 2)' chg='j["lod_switches"]' \
  levels='"/".join(str(s["lod"]) for s in j["seconds_series"])')"
hc_ok "$ok" "lod_final 2 (at level 2 from t = $at s on; $chg changes; level each second: $levels)"

echo "(d) for contrast, not asserted: level 2 over 3 Mbit/s without acks"
hc_shape 3mbit
sleep 1
hc_view noack-3 --lod 2 --no-ack --seconds 12 --warmup 3 || echo "  handcast-view: $(tail -1 "$hc_out/noack-3.txt")"
hc_row noack-3 "3 Mbit/s" 2 no-ack
eval "$(hc_eval "$hc_out/noack-3.json" p99='j["latency_ms"]["p99"]' a='series_p99(j, 3, 4)' \
  b='series_p99(j, 11, 12)')"
echo "  latency p99 $p99 ms; per second p99 $a ms at t = 3 s, $b ms at t = 11 s"

echo
hc_table
echo "(warm-up left out of the figures: (a) 3 s, (b) 4 s, (c) 4 s, (d) 3 s; JSON and logs in $hc_out)"
if ((hc_failures > 0)); then
  echo "thin_link: $hc_failures check(s) failed"
  exit 1
fi
echo "thin_link: all checks passed"
