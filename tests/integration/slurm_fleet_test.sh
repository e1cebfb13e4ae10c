#!/usr/bin/env bash
# A casrl fleet on a real (private, single-node) Slurm cluster: `casrl fleet submit --slurm` with 1 learner + 4
# workers (preset tiny), a SIGKILLed worker restarted inside the allocation while training goes on, a SIGKILLed
# learner restarted there too (it resumes from its checkpoint; the workers go on),
# `casrl fleet status`, a requeue that resumes from the checkpoint, scancel -> checkpoint and nothing left behind,
# a resubmission that resumes, and the time-limit signal (SIGTERM to the batch shell) -> checkpoint, COMPLETED.
#
#   slurm_fleet_test.sh CASRL_CLI
#
# The cluster (munged + slurmctld + slurmd, deploy/slurm/local-cluster.sh) lives in a temp dir on random free
# ports; nothing in /etc is read or written. A trap tears it down, also on failure or Ctrl-C.
# Exit: 0 pass, 1 fail, 77 skip (not root, or the Slurm packages of deploy/debian-packages.txt are missing).
set -u -o pipefail

[ $# -eq 1 ] || { echo "usage: $0 CASRL_CLI" >&2; exit 2; }
CLI=$(cd "$(dirname "$1")" && echo "$(pwd)/$(basename "$1")")
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
SRC=$(cd "$HERE/../.." && pwd)
T0=$(date +%s.%N)
log() { printf '[slurm_fleet %5.1fs] %s\n' "$(awk -v a="$(date +%s.%N)" -v b="$T0" 'BEGIN { print a - b }')" "$*"; }

if [ "$(id -u)" -ne 0 ]; then
  echo "SKIP: a private Slurm cluster needs root (slurmd starts job steps as their users)"
  exit 77
fi
for b in slurmctld slurmd sbatch munged mungekey; do
  command -v "$b" >/dev/null || {
    echo "SKIP: $b not installed (packages slurmctld slurmd slurm-client munge, deploy/debian-packages.txt)"
    exit 77
  }
done
[ -x "$CLI" ] || { echo "FAIL: $CLI is not an executable"; exit 1; }

# shellcheck source=../../deploy/slurm/local-cluster.sh
. "$SRC/deploy/slurm/local-cluster.sh"
DOMAIN=$((${CASRL_TEST_DOMAIN_BASE:-40} + 14))
WORKERS=4
WORK=$(mktemp -d "${TMPDIR:-/tmp}/casrl-slurm-test.XXXXXX")
RUN=$WORK/run
JOB=""
PASSED=0

finish() {
  local rc=$?
  trap - EXIT INT TERM
  if [ "$PASSED" != 1 ] && [ -d "$RUN" ]; then
    for f in "$RUN"/slurm-*.out "$RUN"/learner.log "$RUN"/worker-*.log "$RUN"/discovery.log; do
      [ -f "$f" ] && { echo "----- tail of $(basename "$f") -----"; tail -n 15 "$f"; }
    done
    [ -n "${SLURM_TEST_DIR:-}" ] && tail -n 20 "$SLURM_TEST_DIR"/log/slurmctld.log 2>/dev/null
  fi
  SLURM_TEST_KEEP_LOGS=$([ "$PASSED" = 1 ] || echo "$WORK/slurm-logs") slurm_down
  if [ "$PASSED" = 1 ]; then rm -rf "$WORK"; else echo "[slurm_fleet] logs kept in $WORK"; fi
  [ "$rc" = 0 ] && [ "$PASSED" != 1 ] && rc=1
  exit "$rc"
}
trap finish EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
fail() { echo "FAIL: $*"; exit 1; }

updates() {  # updates the learner has logged (its log is appended across job runs)
  awk -F, '$1 ~ /^[0-9]+$/ { n = $1 } END { print n + 0 }' "$RUN/learner_log.csv" 2>/dev/null || echo 0
}
count() { local n; n=$(grep -c -- "$1" "$2" 2>/dev/null); echo "${n:-0}"; }
job_state() { timeout 10 scontrol show job -o "$JOB" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2; }
wait_for() {  # wait_for SECONDS DESCRIPTION CMD...: poll CMD every 0.2 s
  local secs=$1 what=$2
  shift 2
  local deadline
  deadline=$(awk -v n="$(date +%s.%N)" -v s="$secs" 'BEGIN { printf "%.3f", n + s }')
  until "$@"; do
    if awk -v n="$(date +%s.%N)" -v d="$deadline" 'BEGIN { exit !(n > d) }'; then
      fail "within $secs s: $what (job state $(job_state))"
    fi
    sleep 0.2
  done
}
# PIDs of this cluster's casrl-worker processes with --id $1 (not the srun clients that launched them).
worker_pids() {
  local pid
  for pid in $(slurm_leftovers); do
    [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = casrl-worker ] || continue
    tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | grep -Eq -- "--id $1 " && echo "$pid"
  done
}

slurm_up || fail "the private Slurm cluster did not start"
log "cluster up ($SLURM_CONF)"
DS_PORT=$(for ((i = 0; i < 100; i++)); do
  p=$((20000 + RANDOM % 20000))
  ss -Hlun "sport = :$p" | grep -q . || { echo "$p"; break; }
done)

# --share-cpus: 6 tasks on this machine's 2 CPUs. The tiny preset updates many times a second; the learner runs
# until scancel (--minutes and the job's --time are backstops).
out=$("$CLI" fleet submit --slurm --workers "$WORKERS" --preset tiny --share-cpus --run-dir "$RUN" --domain "$DOMAIN" \
  --discovery-port "$DS_PORT" --worker-restarts 3 --learner-restarts 2 --set checkpoint_every=2 --updates 1000000 --minutes 4 -- --time=6 2>&1) || fail "fleet submit: $out"
echo "$out"
JOB=$(sed -n 's/^submitted job \([0-9]*\)$/\1/p' <<<"$out")
[ -n "$JOB" ] || fail "fleet submit printed no job id"
grep -q "^run folder $RUN$" <<<"$out" || fail "fleet submit did not print the run folder"
for f in fleet.sbatch fleet.env casrl_qos.xml submit.sh; do [ -s "$RUN/$f" ] || fail "no $f in the run folder"; done
cmp -s "$RUN/casrl_qos.xml" "$SRC/idl/casrl_qos.xml" || fail "the job's QoS file is not idl/casrl_qos.xml"
BATCH_LOG=$RUN/slurm-$JOB.out
log "job $JOB submitted; waiting for every worker to act and the learner to log 3 updates"

all_acting() {
  local i
  for ((i = 1; i <= WORKERS; i++)); do
    [ "$(count "weights v[0-9]* received; acting" "$RUN/worker-$i.log")" -ge 1 ] || return 1
  done
  [ "$(updates)" -ge 3 ]
}
wait_for 60 "every worker acting and >= 3 updates" all_acting
grep -q "discovery server listening on udp 127.0.0.1:$DS_PORT" "$BATCH_LOG" || fail "no discovery server line in the batch log"
grep -q "ROS_DISCOVERY_SERVER=127.0.0.1:$DS_PORT" "$RUN/discovery.env" || fail "discovery.env lacks the server address"
log "fleet training: update $(updates), 4 workers acting"

# ---------------------------------------------------------------------------------------------------------------
# A worker's process dies (SIGKILL): its step fails, fleet.sbatch restarts it, the others and the learner go on.
victim=$(worker_pids 2)
[ -n "$victim" ] && [ "$(wc -w <<<"$victim")" = 1 ] || fail "expected one casrl-worker --id 2 process, found '$victim'"
u_kill=$(updates)
kill -KILL "$victim"
log "SIGKILLed worker 2 (pid $victim) at update $u_kill"
restarted() {
  grep -q "worker 2: restarted (restart 1)" "$BATCH_LOG" &&
    [ "$(count "weights v[0-9]* received; acting" "$RUN/worker-2.log")" -ge 2 ] &&
    [ "$(updates)" -ge $((u_kill + 2)) ]
}
wait_for 45 "worker 2 restarted and acting again, and 2 more updates" restarted
grep -q "worker 2: step ended with exit status 137; restart 1/3" "$BATCH_LOG" || fail "the restart is not logged with its cause"
new=$(worker_pids 2)
[ -n "$new" ] && [ "$new" != "$victim" ] || fail "worker 2 has no new process"
for i in 1 3 4; do
  [ "$(count "weights v[0-9]* received; acting" "$RUN/worker-$i.log")" = 1 ] || fail "worker $i was restarted too"
done
log "worker 2 is back (pid $new); update $(updates)"

# `casrl fleet status`: the job and its steps next to the monitor's view (through the job's discovery server).
st_ok() {
  "$CLI" fleet status "$JOB" >"$WORK/status.txt" 2>&1 &&
    grep -q "^job $JOB: RUNNING" "$WORK/status.txt" &&
    grep -q "^learner   training" "$WORK/status.txt" &&
    [ "$(grep -cE "^ +[1-4]  (running|quota done|waiting)" "$WORK/status.txt")" = 4 ]
}
wait_for 30 "casrl fleet status shows the job RUNNING, the learner training and 4 workers" st_ok
grep -q "worker restarts in this job: 1" "$WORK/status.txt" || fail "fleet status does not count the restart"
for s in discovery learner worker1 worker2 worker3 worker4; do
  grep -Eq "^  $JOB\.[0-9]+ +$s " "$WORK/status.txt" || fail "fleet status does not list step $s"
done
cat "$WORK/status.txt"

# ---------------------------------------------------------------------------------------------------------------
# The learner's process dies (SIGKILL): fleet.sbatch restarts its step, the learner resumes from its checkpoint,
# the workers (not restarted) take the new session's weights, and training goes on.
learner_pids() {
  local pid
  for pid in $(pgrep -f -- "--run-dir $RUN " 2>/dev/null); do
    [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = casrl-learner ] && echo "$pid"
  done
}
wait_for 30 "a periodic checkpoint to resume from" test -s "$RUN/checkpoint.ckpt"
lvictim=$(learner_pids)
[ -n "$lvictim" ] && [ "$(wc -w <<<"$lvictim")" = 1 ] || fail "expected one casrl-learner process, found '$lvictim'"
n_resumed=$(count "resumed from $RUN/checkpoint.ckpt" "$RUN/learner.log")
u_lkill=$(updates)
kill -KILL "$lvictim"
log "SIGKILLed the learner (pid $lvictim) at update $u_lkill"
learner_back() {
  grep -q "learner: restarted (restart 1)" "$BATCH_LOG" &&
    [ "$(count "resumed from $RUN/checkpoint.ckpt" "$RUN/learner.log")" -gt "$n_resumed" ] &&
    [ "$(updates)" -ge $((u_lkill + 2)) ]
}
wait_for 60 "the learner restarted, resumed from its checkpoint and logged 2 more updates" learner_back
grep -q "learner: step ended with exit status 137; restart 1/" "$BATCH_LOG" || fail "the learner's restart is not logged with its cause"
for i in 1 3 4; do
  [ "$(count "weights v[0-9]* received; acting" "$RUN/worker-$i.log")" = 1 ] || fail "worker $i was restarted with the learner"
done
"$CLI" fleet status "$JOB" --run-dir "$RUN" >"$WORK/status2.txt" 2>&1
grep -q "learner restarts in this job: 1" "$WORK/status2.txt" || { cat "$WORK/status2.txt"; fail "fleet status does not count the learner's restart"; }
log "learner is back (pid $(learner_pids)); update $(updates)"

# Requeue (what preemption does): the job is stopped (SIGTERM: the learner checkpoints), queued again and resumed
# from the run folder. The requeued job is held for 120 s; StartTime=now releases it (in a later second than the
# requeue: see below).
u_requeue=$(updates)
timeout 10 scontrol requeue "$JOB" || fail "scontrol requeue failed"
log "requeued job $JOB at update $u_requeue"
wait_for 30 "the learner's checkpoint on requeue" grep -q "checkpoint .*checkpoint.ckpt (update" "$RUN/learner.log"
ck_update=$(grep -o "checkpoint .*checkpoint.ckpt (update [0-9]*" "$RUN/learner.log" | tail -n1 | grep -o "[0-9]*$")
[ "$ck_update" -ge 3 ] || fail "checkpoint at update $ck_update"
pending() { [ "$(job_state)" = PENDING ]; }
wait_for 30 "the requeued job pending" pending
# slurmd revoked the first run's credential when it killed the job, and it rejects any credential of the same job
# whose creation time, in whole seconds, is not later than that ("Job credential revoked": the job FAILS). The
# revocation happened before the job became PENDING, so release it only once the clock has left that second.
pending_s=$(date +%s)
until [ "$(date +%s)" -gt "$pending_s" ]; do sleep 0.05; done
timeout 10 scontrol update jobid="$JOB" StartTime=now || fail "scontrol update StartTime=now failed"
resumed() {
  grep -q "resumed from $RUN/checkpoint.ckpt at update $ck_update" "$RUN/learner.log" &&
    [ "$(updates)" -ge $((ck_update + 2)) ]
}
wait_for 45 "the requeued job resumed from update $ck_update and trained 2 more updates" resumed
grep -q "run 2 (SLURM_RESTART_COUNT=1): the learner resumes" "$BATCH_LOG" || fail "the batch log does not show the second run"
log "requeued run resumed from update $ck_update; now at update $(updates)"

# ---------------------------------------------------------------------------------------------------------------
# scancel: every step gets SIGTERM, the learner writes its checkpoint, nothing is left.
n_ck=$(count "checkpoint .*checkpoint.ckpt (update" "$RUN/learner.log")
timeout 10 scancel "$JOB" || fail "scancel failed"
log "scancel $JOB"
gone() { [ -z "$(timeout 10 squeue -h -o %i 2>/dev/null)" ] && [ -z "$(slurm_leftovers)" ]; }
wait_for 30 "the job gone from squeue and no job process left" gone
[ "$(job_state)" = CANCELLED ] || fail "job state $(job_state) after scancel (want CANCELLED)"
[ "$(count "checkpoint .*checkpoint.ckpt (update" "$RUN/learner.log")" -gt "$n_ck" ] || fail "no checkpoint on scancel"
final=$(grep -o "checkpoint .*checkpoint.ckpt (update [0-9]*" "$RUN/learner.log" | tail -n1 | grep -o "[0-9]*$")
info=$("$CLI" ckpt info "$RUN/checkpoint.ckpt" 2>&1) || fail "casrl ckpt info: $info"
grep -Eq "update:? +$final\b" <<<"$info" || { echo "$info"; fail "the checkpoint is not at update $final"; }
[ "$final" -ge $((ck_update + 2)) ] || fail "final checkpoint at update $final (resumed at $ck_update)"
for i in 1 2 3 4; do
  grep -q "worker $i stopped:" "$RUN/worker-$i.log" || fail "worker $i did not stop cleanly on scancel"
done
left=$(slurm_leftovers)
[ -z "$left" ] || fail "processes left after scancel: $left"
log "scancel: job CANCELLED, checkpoint at update $final, nothing left"

# ---------------------------------------------------------------------------------------------------------------
# Resubmitted (RUN/submit.sh), the new job resumes from the run folder. Then the signal the time limit sends
# (--signal=B:TERM@120: SIGTERM to the batch shell only) stops it gracefully: the batch shell asks the learner
# to checkpoint, stops the workers, and the job COMPLETES with the learner's exit status 0.
out=$(sh "$RUN/submit.sh" 2>&1) || fail "resubmitting with submit.sh: $out"
JOB=$(head -n1 <<<"$out" | tr -d '[:space:]')
[[ "$JOB" =~ ^[0-9]+$ ]] || fail "submit.sh printed '$out'"
log "resubmitted as job $JOB"
resumed2() {
  grep -q "resumed from $RUN/checkpoint.ckpt at update $final" "$RUN/learner.log" && [ "$(updates)" -ge $((final + 2)) ]
}
wait_for 45 "the resubmitted job resumed from update $final and trained 2 more updates" resumed2
n_ck=$(count "checkpoint .*checkpoint.ckpt (update" "$RUN/learner.log")
timeout 10 scancel --batch --signal=TERM "$JOB" || fail "scancel --batch --signal=TERM failed"
completed() { [ "$(job_state)" = COMPLETED ] && [ -z "$(slurm_leftovers)" ]; }
wait_for 30 "the job COMPLETED after SIGTERM to its batch shell" completed
timeout 10 scontrol show job -o "$JOB" | grep -q "ExitCode=0:0" || fail "job $JOB did not exit 0"
grep -q "SIGTERM: stopping the learner" "$RUN/slurm-$JOB.out" || fail "the batch shell did not log the SIGTERM"
grep -q "fleet down (learner exit status 0)" "$RUN/slurm-$JOB.out" || fail "the batch shell did not end the fleet"
[ "$(count "checkpoint .*checkpoint.ckpt (update" "$RUN/learner.log")" -gt "$n_ck" ] || fail "no checkpoint on the batch SIGTERM"
log "time-limit signal: job $JOB COMPLETED with a checkpoint"

# Errors name the problem: an unknown job, a partition the cluster does not have (nothing is queued).
out=$("$CLI" fleet status 999999 2>&1)
rc=$?
[ "$rc" = 3 ] && grep -q "job 999999: not known to Slurm" <<<"$out" || fail "fleet status of an unknown job: rc $rc: $out"
out=$("$CLI" fleet submit --slurm --workers 1 --preset tiny --run-dir "$WORK/bad" --partition nosuch 2>&1)
rc=$?
[ "$rc" != 0 ] && grep -q "sbatch failed (exit 1): .*invalid partition" <<<"$out" || fail "submit to a bad partition: rc $rc: $out"
[ -z "$(timeout 10 squeue -h -o %i)" ] || fail "a job was queued by the failed submission"

PASSED=1
log "PASS: worker 2 restarted, learner restarted and resumed, requeue resumed at update $ck_update, scancel checkpoint at update $final, resubmission resumed, batch SIGTERM completed"
