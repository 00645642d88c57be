#!/usr/bin/env bash
# Soak test of mocapd (not a unit test): SOAK_SECONDS (default 300) of 120 fps synthetic input
# (the embedded default's 8-camera rig playing the bundled walk at speed 4) through mocapd with
# the One Euro filter (the bundled model runs at 30 fps only) and recording on, watched by two
# subscribers: `mocap echo` (keeps up) and a deliberately slow Python subscriber (sleeps
# SOAK_SLOW_SLEEP_MS per message, so the server must drop for it and for nobody else).
# Reports mocapd's RSS (after warm-up vs at the end, and its peak), drops, latency and what each
# subscriber got; then kills mocapd with SIGKILL while it records and checks that
# `mocap session info` reads the file it left.
#
#   bash scripts/soak.sh                    # 5 minutes
#   SOAK_SECONDS=60 bash scripts/soak.sh    # 1 minute
#
# Environment: SOAK_SECONDS, SOAK_WARMUP_SECONDS (10), SOAK_SLOW_SLEEP_MS (20),
# SOAK_MAX_GROWTH_MB (32: more RSS growth than this fails), SOAK_MAX_MISSED_PCT (1: the fast
# subscriber missing more of the frames than this fails), SOAK_DATA_ENDPOINT /
# SOAK_CONTROL_ENDPOINT (tcp://127.0.0.1:47670 / 47671), MOCAP_BUILD_DIR (build), SOAK_KEEP=1
# (keep the work folder, recording included, which is otherwise removed after a pass).
# Exit status 0 when the memory stayed within bounds, the fast subscriber got (nearly) every
# frame despite the slow one, and the killed recording is readable; 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${SOAK_SECONDS:-300}"
warmup="${SOAK_WARMUP_SECONDS:-10}"
slow_ms="${SOAK_SLOW_SLEEP_MS:-20}"
max_growth_mb="${SOAK_MAX_GROWTH_MB:-32}"
max_missed_pct="${SOAK_MAX_MISSED_PCT:-1}"
data="${SOAK_DATA_ENDPOINT:-tcp://127.0.0.1:47670}"
control="${SOAK_CONTROL_ENDPOINT:-tcp://127.0.0.1:47671}"
bin="${MOCAP_BUILD_DIR:-build}/service"
# Debian's python3 has python3-zmq (another python3 first on PATH may not).
python="${SOAK_PYTHON:-$( [ -x /usr/bin/python3 ] && echo /usr/bin/python3 || echo python3 )}"
"$python" -c 'import zmq' 2>/dev/null || {
  echo "soak: $python cannot import zmq (apt-get install python3-zmq, or set SOAK_PYTHON)" >&2
  exit 2
}
for tool in "$bin/mocapd" "$bin/mocap"; do
  [ -x "$tool" ] || { echo "soak: $tool not built (ninja -C build mocapd mocap)" >&2; exit 2; }
done
if [ "$seconds" -le "$warmup" ]; then
  echo "soak: SOAK_SECONDS ($seconds) must exceed SOAK_WARMUP_SECONDS ($warmup)" >&2
  exit 2
fi

work="$(mktemp -d /tmp/mocap_soak.XXXXXX)"
cat > "$work/mocapd.yaml" <<EOF
# written by scripts/soak.sh: the embedded default at 120 fps, classical filter, recording on
input:
  synthetic:
    speed: 4
filter:
  kind: one_euro
  lookahead: 0
publish:
  data_endpoint: "$data"
  control_endpoint: "$control"
recording:
  enabled: true
  dir: "$work/rec"
logging:
  level: warn
  stats_interval_s: 5
  file: "$work/mocapd.log"
EOF

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT

rss_kb() { awk -v k="$2:" '$1 == k { print $2 }' "/proc/$1/status"; }
status_json() { "$bin/mocap" status --json --data-endpoint "$data" --control-endpoint "$control"; }

"$bin/mocapd" --config "$work/mocapd.yaml" > "$work/mocapd.out" 2>&1 &
mocapd_pid=$!
pids+=("$mocapd_pid")
for _ in $(seq 50); do
  status_json > /dev/null 2>&1 && break
  kill -0 "$mocapd_pid" 2>/dev/null || { cat "$work/mocapd.out" >&2; exit 1; }
  sleep 0.2
done
echo "soak: mocapd pid $mocapd_pid, 120 fps synthetic input for $seconds s, work folder $work"

"$bin/mocap" echo --data-endpoint "$data" --control-endpoint "$control" --duration "$seconds" \
  --interval 10 > "$work/echo.out" 2>&1 &
echo_pid=$!
pids+=("$echo_pid")
# The slow subscriber: a plain SUB socket with a small queue, sleeping on every frame.
"$python" - "$data" "$seconds" "$slow_ms" > "$work/slow.out" 2>&1 <<'EOF' &
import sys, time, zmq
endpoint, seconds, sleep_ms = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
sub = zmq.Context().socket(zmq.SUB)
sub.setsockopt(zmq.RCVHWM, 10)
sub.setsockopt(zmq.SUBSCRIBE, b"frame\0")
sub.connect(endpoint)
end, frames = time.monotonic() + seconds, 0
while time.monotonic() < end:
    if sub.poll(100):
        sub.recv()
        frames += 1
        time.sleep(sleep_ms / 1000.0)
print(f"slow subscriber: {frames} frames in {seconds:.0f} s ({frames / seconds:.1f} fps)")
EOF
slow_pid=$!
pids+=("$slow_pid")

sleep "$warmup"
rss_start=$(rss_kb "$mocapd_pid" VmRSS)
echo "soak: RSS after ${warmup} s warm-up: $((rss_start / 1024)) MB"
elapsed=$warmup
while [ "$elapsed" -lt "$seconds" ]; do
  step=$(( seconds - elapsed < 30 ? seconds - elapsed : 30 ))
  sleep "$step"
  elapsed=$((elapsed + step))
  kill -0 "$mocapd_pid" 2>/dev/null || { echo "soak: mocapd died" >&2; cat "$work/mocapd.out" >&2; exit 1; }
  echo "soak: t=${elapsed}s RSS $(( $(rss_kb "$mocapd_pid" VmRSS) / 1024 )) MB"
done
wait "$echo_pid" "$slow_pid" || true
rss_end=$(rss_kb "$mocapd_pid" VmRSS)
rss_peak=$(rss_kb "$mocapd_pid" VmHWM)
status_json > "$work/status.json"

# SIGKILL while recording: the file must still be readable up to its last whole record.
kill -KILL "$mocapd_pid"
wait "$mocapd_pid" 2>/dev/null || true
session=$(ls -t "$work"/rec/*.mocap 2>/dev/null | head -1 || true)
session_ok=0
if [ -n "$session" ] && "$bin/mocap" session info "$session" > "$work/session.out" 2>&1; then
  session_ok=1
fi

echo "soak: the fast subscriber (mocap echo, last report):"
grep -v '^$' "$work/echo.out" | tail -4 | sed 's/^/  /'
sed 's/^/  /' "$work/slow.out"
set +e
python3 - "$work/status.json" "$rss_start" "$rss_end" "$rss_peak" "$max_growth_mb" \
  "$max_missed_pct" "$session_ok" "$session" "$work/session.out" "$work/echo.out" \
  "$work/slow.out" <<'EOF'
import json, re, sys
(status_file, rss_start, rss_end, rss_peak, max_growth, max_missed, session_ok, session, session_out,
 echo, slow) = sys.argv[1:]
s = json.load(open(status_file))
st, rec = s.get("stats", {}), s.get("recording", {})
n = lambda d, k: int(d.get(k, 0))
growth_mb = (int(rss_end) - int(rss_start)) / 1024
print(f"soak: mocapd RSS {int(rss_start) / 1024:.1f} MB after warm-up -> {int(rss_end) / 1024:.1f} MB "
      f"at the end (growth {growth_mb:+.1f} MB), peak {int(rss_peak) / 1024:.1f} MB")
print(f"soak: published {n(st, 'frames_out')} frames, fps in {st.get('fps_in', 0):.1f} out "
      f"{st.get('fps_out', 0):.1f}; latency (last 5 s) p50 {n(st, 'latency_p50_ns') / 1e6:.2f} ms "
      f"p99 {n(st, 'latency_p99_ns') / 1e6:.2f} ms")
print(f"soak: server drops: input queue {n(st, 'input_queue_drops')}, output queue "
      f"{n(st, 'output_queue_drops')}; incomplete sets {n(st, 'incomplete_sets')}, late frames "
      f"{n(st, 'late_frames')}, ik failures {n(st, 'ik_failures')}")
print(f"soak: recording {rec.get('path', '?')}: {n(rec, 'records_written')} records, "
      f"{n(rec, 'bytes_written') / 1e6:.1f} MB, {n(rec, 'records_dropped')} records dropped")
print(f"soak: after SIGKILL, mocap session info {session}: {'OK' if session_ok == '1' else 'FAILED'}")
for line in open(session_out).read().splitlines()[:4]:
    print("  " + line)
summary = re.search(r"mocap echo: (\d+) frames, (\d+) missed", open(echo).read())
got, missed = (int(summary[1]), int(summary[2])) if summary else (0, 0)
missed_pct = 100.0 * missed / max(1, got + missed)
print(f"soak: fast subscriber: {got} frames, {missed} missed ({missed_pct:.2f}%)")
slow_ran = "slow subscriber:" in open(slow).read()
if not slow_ran:
    print("soak: FAILED: the slow subscriber did not run")
ok = (growth_mb <= float(max_growth) and session_ok == "1" and got > 0 and
      missed_pct <= float(max_missed) and slow_ran)
if got == 0 or missed_pct > float(max_missed):
    print(f"soak: FAILED: the fast subscriber missed {missed_pct:.2f}% (limit {max_missed}%)")
if growth_mb > float(max_growth):
    print(f"soak: FAILED: RSS grew {growth_mb:.1f} MB (limit {max_growth} MB)")
print("soak: " + ("PASSED" if ok else "FAILED"))
sys.exit(0 if ok else 1)
EOF
verdict=$?
# The recording is ~40 MB a minute: kept when the soak failed or SOAK_KEEP=1.
if [ "$verdict" = 0 ] && [ "${SOAK_KEEP:-0}" != 1 ]; then
  rm -rf "$work"
else
  echo "soak: kept $work"
fi
exit "$verdict"
