#!/usr/bin/env bash
# `cmake --install` puts a working tool under a prefix: casrl, casrl-learner, casrl-worker in bin/, the QoS file
# and the deploy files in share/casrl/; the installed casrl runs, finds the processes beside it (or on PATH) and
# its data files under the prefix, never in the source tree.
#
#   install_test.sh BUILD_DIR SOURCE_DIR
set -u -o pipefail
[ $# -eq 2 ] || { echo "usage: $0 BUILD_DIR SOURCE_DIR" >&2; exit 2; }
BUILD=$1
SRC=$2
WORK=$(mktemp -d "${TMPDIR:-/tmp}/casrl-install-test.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
P=$WORK/prefix

# (cmake is not a casrl process: the tsan test preset's LD_PRELOAD, an instrumented shim, would crash it)
env -u LD_PRELOAD cmake --install "$BUILD" --prefix "$P" >"$WORK/install.log" 2>&1 || { cat "$WORK/install.log"; fail "cmake --install"; }
for f in bin/casrl bin/casrl-learner bin/casrl-worker share/casrl/slurm/fleet.sbatch share/casrl/slurm/local-cluster.sh \
  share/casrl/k8s/Dockerfile share/casrl/debian-packages.txt share/casrl/install-deps.sh; do
  [ -e "$P/$f" ] || fail "$f not installed"
done
for f in bin/casrl bin/casrl-learner bin/casrl-worker share/casrl/slurm/fleet.sbatch share/casrl/install-deps.sh; do
  [ -x "$P/$f" ] || fail "$f is not executable"
done
cmp -s "$P/share/casrl/casrl_qos.xml" "$SRC/idl/casrl_qos.xml" || fail "share/casrl/casrl_qos.xml is not idl/casrl_qos.xml"
"$P/bin/casrl" --help >"$WORK/help.txt" 2>&1 || fail "installed casrl --help"
for c in fleet monitor health deploy train; do grep -q "^  $c" "$WORK/help.txt" || fail "casrl --help lacks $c"; done
"$P/bin/casrl-learner" --help >/dev/null || fail "installed casrl-learner --help"
"$P/bin/casrl-worker" --help >/dev/null || fail "installed casrl-worker --help"

# The installed casrl uses the installed processes and data files (the source tree is hidden by running it
# from an empty folder with a PATH that has only the system).
cd "$WORK" || fail "cd"
PATH=/usr/bin:/bin "$P/bin/casrl" fleet submit --slurm --workers 2 --preset tiny --run-dir "$WORK/run" --dry-run \
  >"$WORK/submit.txt" 2>&1 || { cat "$WORK/submit.txt"; fail "installed fleet submit --dry-run"; }
grep -qx "CASRL_BIN_DIR='$P/bin'" "$WORK/run/fleet.env" || { cat "$WORK/run/fleet.env"; fail "fleet.env does not name $P/bin"; }
cmp -s "$WORK/run/fleet.sbatch" "$P/share/casrl/slurm/fleet.sbatch" || fail "fleet submit did not use the installed fleet.sbatch"
PATH=/usr/bin:/bin "$P/bin/casrl" deploy k8s --workers 1 --image x --out "$WORK/k8s" >/dev/null || fail "installed deploy k8s"
cmp -s "$WORK/k8s/Dockerfile" "$P/share/casrl/k8s/Dockerfile" || fail "deploy k8s did not use the installed Dockerfile"

# Only casrl copied somewhere (e.g. a container layer): casrl-learner / casrl-worker come from PATH.
mkdir -p "$WORK/alone"
cp "$P/bin/casrl" "$WORK/alone/casrl"
PATH=$P/bin:/usr/bin:/bin "$WORK/alone/casrl" fleet submit --slurm --workers 1 --preset tiny --run-dir "$WORK/run2" \
  --dry-run >"$WORK/submit2.txt" 2>&1 || { cat "$WORK/submit2.txt"; fail "fleet submit with the processes on PATH"; }
grep -qx "CASRL_BIN_DIR='$P/bin'" "$WORK/run2/fleet.env" || fail "casrl did not find casrl-learner/worker on PATH"
echo "PASS: installed under $P; casrl --help, the processes and the data files are found from the prefix and PATH"
