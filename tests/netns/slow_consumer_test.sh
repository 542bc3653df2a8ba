#!/usr/bin/env bash
# shellcheck disable=SC2154  # the checks' variables: assigned by eval "$(hc_eval ...)"
# A slow device on a fast link: handcast-view decoding at most 5 frames a second
# (--decode-fps 5) from the real server on loopback, 12 s each, the first 3 s left out.
#
#   (a) level 2 with acks: latency p99 ≤ 600 ms (the server keeps one frame in flight: about
#       one decoding; without flow control the socket buffers fill at the stream's 60 Hz and
#       latency grows by seconds over the run);
#   (b) auto: the device takes 200 ms a frame at every level, so no level keeps up at 60 Hz and
#       a higher one would only cost more: the server must stay at level 0 (it starts there and
#       climbs only while the viewer acknowledges ≥ 95 % of the frames): lod_final 0, no change;
#       and its latency bounded as in (a);
#   (c) for contrast, printed not asserted: level 2 without acks (--no-ack).
#
#   tests/netns/slow_consumer_test.sh [--server BIN] [--view BIN] [--out DIR]
#
# Defaults: build/release's programs, out/slow-consumer-test. About 40 s. No namespace needed.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
# shellcheck source=tests/netns/lib.sh
source "$root/tests/netns/lib.sh"
hc_test_setup slow_consumer "$root/out/slow-consumer-test" "$@"
hc_server_start
slow=(--decode-fps 5 --seconds 12 --warmup 3)

echo "(a) level 2, 5 frames/s decoded, with acks: bounded latency"
hc_view slow-lod2 --lod 2 "${slow[@]}" || echo "  handcast-view: $(tail -1 "$hc_out/slow-lod2.txt")"
hc_row slow-lod2 loopback 2 acks
eval "$(hc_eval "$hc_out/slow-lod2.json" p99='j["latency_ms"]["p99"]' fps='j["fps"]' \
  ok_p99='j["latency_ms"]["p99"] <= 600' ok_fps='j["fps"] >= 3')"
hc_ok "$ok_p99" "latency p99 $p99 ms ≤ 600 ms"
hc_ok "$ok_fps" "it decodes what it can: $fps fps ≥ 3 (at most 5)"

echo "(b) auto, 5 frames/s decoded: stays at level 0"
hc_view slow-auto --lod auto "${slow[@]}" || echo "  handcast-view: $(tail -1 "$hc_out/slow-auto.txt")"
hc_row slow-auto loopback auto acks
eval "$(hc_eval "$hc_out/slow-auto.json" p99='j["latency_ms"]["p99"]' lod='j["lod_final"]' \
  ok_lod='j["lod_final"] == 0 and j["lod_switches"] == 0' ok_p99='j["latency_ms"]["p99"] <= 600' \
  levels='"/".join(str(s["lod"]) for s in j["seconds_series"])')"
hc_ok "$ok_lod" "lod_final $lod, never changed (level each second: $levels)"
hc_ok "$ok_p99" "latency p99 $p99 ms ≤ 600 ms"

echo "(c) for contrast, not asserted: level 2, 5 frames/s decoded, without acks"
hc_view slow-noack --lod 2 --no-ack "${slow[@]}" || echo "  handcast-view: $(tail -1 "$hc_out/slow-noack.txt")"
hc_row slow-noack loopback 2 no-ack
eval "$(hc_eval "$hc_out/slow-noack.json" p99='j["latency_ms"]["p99"]' a='series_p99(j, 3, 4)' \
  b='series_p99(j, 11, 12)')"
echo "  latency p99 $p99 ms; per second p99 $a ms at t = 3 s, $b ms at t = 11 s"

echo
hc_table
echo "(each run 12 s, the first 3 s left out of the figures; JSON and logs in $hc_out)"
if ((hc_failures > 0)); then
  echo "slow_consumer: $hc_failures check(s) failed"
  exit 1
fi
echo "slow_consumer: all checks passed"
