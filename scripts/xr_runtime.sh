#!/bin/sh
# Build Monado (the open OpenXR runtime) with its simulated HMD and null compositor into a project
# cache folder, so the headset path (`uwmr xr --runtime simulated`) runs and is tested on a machine
# with no headset and no GPU. Called by `make xr-runtime`.
#
# The source is Debian's `monado` 25.0.0+dfsg source package (upstream tarball, Boost Software
# License 1.0). It is taken from $MONADO_TARBALL, else from ../shared/xr/ beside the clone, else
# fetched from Debian's archive with `apt-get source` (a private apt setup: the system's sources
# are left untouched). Its sha256 is checked either way. Nothing else is downloaded.
set -eu

VERSION=25.0.0
SHA256=ddfa1899078173bea3db98034dc8b990df727a169f490896570ff6e3bda72113
TARNAME="monado_${VERSION}+dfsg.orig.tar.xz"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
# The build is shared by every clone of this user (as pip's cache is): a clean clone does not build
# it again. UWMR_XR_RUNTIME_CACHE names another folder; without a writable home, the clone's .cache/.
USER_CACHE=${XDG_CACHE_HOME:-${HOME:-/nonexistent}/.cache}/uwmr/xr-runtime
if [ -n "${UWMR_XR_RUNTIME_CACHE:-}" ]; then
  CACHE=$UWMR_XR_RUNTIME_CACHE
elif mkdir -p "$USER_CACHE" 2>/dev/null && [ -w "$USER_CACHE" ]; then
  CACHE=$USER_CACHE
else
  CACHE=$ROOT/.cache/xr-runtime
fi
BUILD=$CACHE/build-$VERSION
JSON=$BUILD/openxr_monado-dev.json
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
PACKAGES="cmake ninja-build pkg-config g++ xz-utils libeigen3-dev libvulkan-dev glslang-tools \
libudev-dev libx11-xcb-dev libxcb-randr0-dev libxrandr-dev libgl-dev libegl-dev mesa-vulkan-drivers"

say() { echo "xr-runtime: $*"; }

if [ -f "$JSON" ] && [ -f "$BUILD/libopenxr_monado.so" ]; then
  say "Monado $VERSION already built: $JSON"
  exit 0
fi

# 1. Debian packages (as root; else the exact command).
missing=""
if command -v dpkg-query >/dev/null 2>&1; then
  for p in $PACKAGES; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
fi
if [ -n "$missing" ]; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    say "installing build packages:$missing"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing >/dev/null
  else
    say "building Monado needs these Debian packages; run:"
    echo "  sudo apt-get install -y --no-install-recommends$missing"
    exit 1
  fi
fi

# 2. The source tarball, sha256 checked.
mkdir -p "$CACHE"
TARBALL=$CACHE/$TARNAME
check() { [ -f "$1" ] && [ "$(sha256sum "$1" | cut -d' ' -f1)" = "$SHA256" ]; }
if ! check "$TARBALL"; then
  rm -f "$TARBALL"
  for cand in "${MONADO_TARBALL:-}" "$ROOT/../shared/xr/$TARNAME"; do
    if [ -n "$cand" ] && check "$cand"; then cp "$cand" "$TARBALL"; break; fi
  done
fi
if ! check "$TARBALL"; then
  # Debian's archive: a private apt configuration with one deb-src line for trixie (Debian 13),
  # so the system's own sources list and state are not touched. apt-get may exit non-zero when
  # the .dsc or .debian.tar.xz is not served although the orig tarball arrived; the checksum
  # below decides.
  APT=$CACHE/apt
  mkdir -p "$APT/lists/partial" "$APT/archives/partial" "$APT/etc" "$APT/src"
  echo "deb-src http://deb.debian.org/debian trixie main" > "$APT/etc/sources.list"
  aptopt="-o Dir::Etc::SourceList=$APT/etc/sources.list -o Dir::Etc::SourceParts=/nonexistent \
-o Dir::State::Lists=$APT/lists -o Dir::Cache=$APT -o Debug::NoLocking=1"
  say "fetching $TARNAME from Debian's source package (apt-get source)"
  # shellcheck disable=SC2086
  if command -v apt-get >/dev/null 2>&1 && apt-get $aptopt -qq update >/dev/null 2>&1; then
    # The Debian revision may move on (-3, ...): the orig tarball is the same, its sha256 decides.
    for pkg in "monado=${VERSION}+dfsg-2" monado; do
      [ -f "$APT/src/$TARNAME" ] && break
      # shellcheck disable=SC2086
      (cd "$APT/src" && apt-get $aptopt -qq source --download-only "$pkg" >/dev/null 2>&1 || true)
    done
    [ -f "$APT/src/$TARNAME" ] && mv "$APT/src/$TARNAME" "$TARBALL"
  fi
fi
if ! check "$TARBALL"; then
  say "could not get $TARNAME with sha256 $SHA256 (not beside the clone in ../shared/xr/, not from Debian's archive; set MONADO_TARBALL=<path> to a copy)"
  rm -f "$TARBALL"
  exit 1
fi

# 3. Configure and build only the runtime library (simulated HMD, null compositor; hardware
# drivers, service, IPC, samples and tests off). The main compositor stays ON: with it OFF the
# runtime target still links comp_main and the build fails.
# An interrupted build resumes in $BUILD.tmp (ninja rebuilds only what is missing).
SRC=$CACHE/src-$VERSION
if [ ! -f "$SRC/.extracted" ]; then
  rm -rf "$SRC"
  mkdir -p "$SRC"
  tar -xJf "$TARBALL" -C "$SRC" --strip-components=1
  touch "$SRC/.extracted"
fi
# Every hardware driver off (only the simulated HMD): fewer packages, a shorter build, and no
# driver that links a module switched off here (drv_remote needs aux_vive).
drivers=""
for d in ANDROID ARDUINO DAYDREAM DEPTHAI EUROC HANDTRACKING HDK HYDRA ILLIXR NS OHMD OPENGLOVES \
         PSMV PSSENSE PSVR QWERTY REALSENSE REMOTE RIFT_S ROKID SIMULAVR STEAMVR_LIGHTHOUSE SURVIVE \
         TWRAP ULV2 ULV5 VF VIVE WMR XREAL_AIR; do
  drivers="$drivers -DXRT_BUILD_DRIVER_$d=OFF"
done
say "building Monado $VERSION with $JOBS jobs (a few minutes)"
start=$(date +%s)
# shellcheck disable=SC2086
cmake -S "$SRC" -B "$BUILD.tmp" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DXRT_FEATURE_SERVICE=OFF -DXRT_MODULE_IPC=OFF -DXRT_MODULE_COMPOSITOR_MAIN=ON \
  -DXRT_MODULE_COMPOSITOR_NULL=ON -DBUILD_TESTING=OFF -DXRT_BUILD_SAMPLES=OFF \
  -DXRT_FEATURE_STEAMVR_PLUGIN=OFF -DXRT_MODULE_MONADO_CLI=OFF -DXRT_MODULE_AUX_VIVE=OFF \
  -DXRT_BUILD_DRIVER_SIMULATED=ON $drivers > "$CACHE/cmake.log" 2>&1 || {
    say "cmake configure failed; see $CACHE/cmake.log"; tail -n 20 "$CACHE/cmake.log"; exit 1; }
ninja -C "$BUILD.tmp" -j "$JOBS" openxr_monado > "$CACHE/ninja.log" 2>&1 || {
    say "build failed; see $CACHE/ninja.log"; tail -n 20 "$CACHE/ninja.log"; exit 1; }
# The manifest names the library by its build path: move the finished build to its final place
# and write the manifest there, so a half-built folder is never taken for a runtime.
lib=$(find "$BUILD.tmp" -name libopenxr_monado.so | head -n 1)
[ -n "$lib" ] || { say "build finished without libopenxr_monado.so"; exit 1; }
rm -rf "$BUILD"
mkdir -p "$BUILD"
cp "$lib" "$BUILD/libopenxr_monado.so"
cat > "$JSON" <<EOF
{
    "file_format_version": "1.0.0",
    "runtime": {
        "name": "Monado",
        "library_path": "./libopenxr_monado.so"
    }
}
EOF
rm -rf "$BUILD.tmp" "$SRC"
say "built in $(( $(date +%s) - start )) s: $JSON"
