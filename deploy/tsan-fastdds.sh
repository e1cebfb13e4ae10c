#!/usr/bin/env bash
# Builds Debian's own Fast DDS source (the libfastrtps2.9 the release build links) with -fsanitize=thread into a
# prefix, so the tsan preset sees Fast DDS's locks and atomics instead of reporting its internal hand-overs as races
# (see docs/reliability.md, "ThreadSanitizer preset"). Fast CDR and foonathan-memory stay Debian's: they start no
# threads and take no locks of their own, so TSan has nothing to miss in them.
#
#   deploy/tsan-fastdds.sh [PREFIX]        default PREFIX: /work/tsan-deps/fastdds (or $CASRL_TSAN_FASTDDS)
#
# Then: cmake --preset tsan -DCASRL_TSAN_FASTDDS=PREFIX (the preset's default is the same path) and build the tsan
# tree; every casrl binary of that tree is linked against PREFIX/lib with an rpath to it.
# Environment: CASRL_TSAN_JOBS (default 1), CASRL_TSAN_NICE (default 19): a long, low-priority build on a shared
# machine. Re-running resumes an interrupted build (make is incremental) and is a no-op once installed.
set -euo pipefail
prefix="${1:-${CASRL_TSAN_FASTDDS:-/work/tsan-deps/fastdds}}"
work="$(dirname "$prefix")/src"
jobs="${CASRL_TSAN_JOBS:-1}"
niceness="${CASRL_TSAN_NICE:-19}"
log() { echo "tsan-fastdds: $*" >&2; }

if [ -f "$prefix/.casrl-tsan-done" ]; then
  log "already installed in $prefix"; exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
export DEBIAN_FRONTEND=noninteractive

# 1. Debian's source archive: the same suites as the binary sources, as deb-src (the base image lists only deb).
src_list=/etc/apt/sources.list.d/casrl-deb-src.sources
if ! grep -rqs '^Types:.*deb-src' /etc/apt/sources.list.d/ && ! grep -qs '^deb-src' /etc/apt/sources.list; then
  log "adding deb-src entries ($src_list)"
  # Copy every enabled deb822 stanza of debian.sources with Types: deb-src.
  $sudo sh -c "sed -e 's/^Types: deb$/Types: deb-src/' /etc/apt/sources.list.d/debian.sources > $src_list"
  $sudo apt-get update -qq
fi

# 2. What the build needs (besides a compiler): Debian's build dependencies of fastdds, minus its documentation.
need=(dpkg-dev cmake g++ libasio-dev libboost-dev libfastcdr-dev libfoonathan-memory-dev libsqlite3-dev libssl-dev
      libtinyxml2-dev nlohmann-json3-dev tao-pegtl-dev)
missing=()
for p in "${need[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing ${missing[*]}"
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# 3. The source of the installed binary package's version (so headers and ABI match what the release tree uses).
version="$(dpkg-query -W -f='${source:Version}' libfastrtps2.9)"
mkdir -p "$work"
srcdir="$(find "$work" -maxdepth 1 -type d -name 'fastdds-*' | head -1)"
if [ -z "$srcdir" ]; then
  log "fetching fastdds source $version into $work"
  (cd "$work" && apt-get source -qq "fastdds=$version")
  srcdir="$(find "$work" -maxdepth 1 -type d -name 'fastdds-*' | head -1)"
fi
[ -n "$srcdir" ] || { log "no fastdds source tree in $work"; exit 1; }

# 4. Configure as debian/rules does (shared library, DDS security on, C++17, -fvisibility-inlines-hidden; no docs,
#    tests or examples), instrumented with TSan, with the rpath kept (Debian skips it; casrl's tsan tree needs it).
build="$work/build-tsan"
if [ ! -f "$build/CMakeCache.txt" ]; then
  log "configuring $srcdir -> $build"
  cmake -S "$srcdir" -B "$build" -G "Unix Makefiles" \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_INSTALL_PREFIX="$prefix" \
    -DCMAKE_C_FLAGS="-fsanitize=thread -fno-omit-frame-pointer" \
    -DCMAKE_CXX_FLAGS="-fsanitize=thread -fno-omit-frame-pointer -fvisibility-inlines-hidden" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=thread" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=thread" \
    -DBUILD_SHARED_LIBS=ON -DSECURITY=ON -DFORCE_CXX=17 -DBUILD_DOCUMENTATION=OFF -DEPROSIMA_BUILD_TESTS=OFF \
    -DCOMPILE_EXAMPLES=OFF -DCOMPILE_TOOLS=OFF -DINSTALL_EXAMPLES=OFF -DINSTALL_TOOLS=OFF \
    -DLIB_INSTALL_DIR="$prefix/lib" >"$work/configure.log" 2>&1 || { tail -40 "$work/configure.log" >&2; exit 1; }
fi

# 5. Build and install (low priority, few jobs: it takes tens of minutes and must not starve other work).
log "building with -j$jobs at nice $niceness (log: $work/build.log)"
start=$(date +%s)
nice -n "$niceness" cmake --build "$build" -j "$jobs" >>"$work/build.log" 2>&1 || { tail -40 "$work/build.log" >&2; exit 1; }
cmake --install "$build" >"$work/install.log" 2>&1 || { tail -20 "$work/install.log" >&2; exit 1; }
echo "$version" >"$prefix/.casrl-tsan-done"
log "installed Fast DDS $version with TSan in $prefix ($(( $(date +%s) - start )) s)"
