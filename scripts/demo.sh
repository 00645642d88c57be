#!/usr/bin/env bash
# The main job: installs the dependencies, builds, starts mocapd on its embedded default (the
# synthetic 8-camera rig playing the bundled walk clip through triangulation, IK and the
# filter, published on tcp://127.0.0.1:5570) and shows what a subscriber receives (mocap echo).
#
#   bash scripts/demo.sh                  # until Ctrl-C (20 s when not run from a terminal)
#   bash scripts/demo.sh --duration 10    # stop by itself after 10 s
#   bash scripts/demo.sh --no-setup ...   # skip install-deps and the build (already done)
#
# MOCAPD_DATA_ENDPOINT / MOCAPD_CONTROL_ENDPOINT / MOCAPD_VIEWER_LISTEN move it off the default
# ports (the live viewer: http://127.0.0.1:8080/); MOCAP_BUILD_DIR names another build folder
# than build/.
set -euo pipefail
cd "$(dirname "$0")/.."

duration=""
setup=1
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration="$2"; shift 2 ;;
    --duration=*) duration="${1#*=}"; shift ;;
    --no-setup) setup=0; shift ;;
    -h|--help) sed -n '2,14p' "$0"; exit 0 ;;
    *) echo "demo.sh: unknown argument '$1' (try --help)" >&2; exit 2 ;;
  esac
done
if [ -z "$duration" ]; then
  if [ -t 1 ]; then duration=0; else duration=20; fi
fi

if [ "$setup" = 1 ]; then
  bash scripts/install-deps.sh
  bash scripts/build.sh
fi

bin="${MOCAP_BUILD_DIR:-build}/service"
data="${MOCAPD_DATA_ENDPOINT:-tcp://127.0.0.1:5570}"
control="${MOCAPD_CONTROL_ENDPOINT:-tcp://127.0.0.1:5571}"
viewer="${MOCAPD_VIEWER_LISTEN:-127.0.0.1:8080}"
echo "demo: mocapd (embedded default: synthetic rig, bundled walk clip) on $data, control $control"
echo "demo: the live 3D viewer: open http://$viewer/ in a browser"
"$bin/mocapd" --data-endpoint "$data" --control-endpoint "$control" --viewer-listen "$viewer" \
  --log-level warn &
mocapd_pid=$!
stop_mocapd() {
  if kill -0 "$mocapd_pid" 2>/dev/null; then
    kill -INT "$mocapd_pid"
    wait "$mocapd_pid" || true
  fi
}
trap stop_mocapd EXIT
trap 'exit 130' INT TERM

echo "demo: mocap echo (per subject: fps, end-to-end latency, dropped frames, tracking state)$( \
  [ "$duration" != 0 ] && echo " for $duration s" || echo ", Ctrl-C to stop")"
status=0
"$bin/mocap" echo --data-endpoint "$data" --control-endpoint "$control" --duration "$duration" || status=$?
if [ "$status" = 0 ]; then
  "$bin/mocap" status --data-endpoint "$data" --control-endpoint "$control" || true
fi
exit "$status"
