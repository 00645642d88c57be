#!/usr/bin/env bash
# Installs every build and test dependency of mocapd from Debian's archive, and the browser
# test's one npm package (playwright-core, pinned in tests/browser/package-lock.json).
# Idempotent: packages already present are left alone. Run as root (or with sudo).
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libceres-dev
  libopencv-core-dev libopencv-calib3d-dev libopencv-imgproc-dev
  libtorch-dev
  libzmq3-dev cppzmq-dev
  libprotobuf-dev protobuf-compiler zlib1g-dev
  libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libyaml-cpp-dev libtomlplusplus-dev nlohmann-json3-dev libcli11-dev
  libwebsocketpp-dev libasio-dev
  nodejs chromium
  python3 python3-zmq python3-protobuf python3-numpy
  # The Blender add-on's test (service/clients/blender): 79 MB, 86 s to download and install here.
  blender
  # The Godot client's test (service/clients/godot), headless Godot 3: 64 MB installed.
  godot3-server
  clang libclang-rt-14-dev
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Debian's npm, unless an npm came with the installed Node.js (NodeSource's does).
command -v npm >/dev/null || missing+=(npm)

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages already installed"
else
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The viewer's browser test drives Chromium with playwright-core (tests/browser/node_modules,
# not committed); installed again only when the lock file changed.
browser_dir="$(cd "$(dirname "$0")/.." && pwd)/tests/browser"
if ! cmp -s "$browser_dir/package-lock.json" "$browser_dir/node_modules/.mocap-installed-lock.json"; then
  echo "install-deps: npm ci in tests/browser (playwright-core)"
  (cd "$browser_dir" && npm ci --no-audit --no-fund --loglevel=error >/dev/null)
  cp "$browser_dir/package-lock.json" "$browser_dir/node_modules/.mocap-installed-lock.json"
fi
