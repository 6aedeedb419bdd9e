#!/usr/bin/env bash
# A real single-node Slurm cluster on this machine, all of it under STATE_DIR,
# for the checks that submit talkbench jobs (docs/scale_out.md, "Proof on a real engine").
#   slurm_local.sh start STATE_DIR    munged with its own key and socket, then
#       slurmctld and slurmd on a generated STATE_DIR/slurm.conf; waits (at
#       most TB_SLURM_START_TIMEOUT s, default 30) until sinfo shows the node
#       idle. Writes STATE_DIR/env: `. STATE_DIR/env` before sbatch, srun, ...
#   slurm_local.sh stop STATE_DIR     cancels the jobs, stops the daemons that
#       start started and waits until none of them, nor any job process, is
#       left. Safe after a failed start, or when nothing runs.
#   slurm_local.sh status STATE_DIR   sinfo and squeue.
#   slurm_local.sh wait STATE_DIR JOBID... [--timeout S]   waits (default
#       600 s) until the jobs are finished, then prints one line per job or
#       array task: "ID STATE EXITCODE REASON". Exit 0 only when every one is
#       COMPLETED; 1 when one is not, is unknown, or the wait timed out.
# The node: `hostname -s`, nproc CPUs (each a core, so CR_Core runs one
# 1-CPU task per CPU), 90 % of MemTotal. No cgroups, no accounting: finished
# jobs stay visible to `scontrol show job` for MinJobAge (600 s). A job whose
# dependency can no longer be met is cancelled (kill_invalid_depend).
# Needs root (SlurmUser=root) and Debian's slurm-wlm and munge.
set -euo pipefail

die() { echo "slurm_local: $*" >&2; exit 1; }
usage() { die "usage: slurm_local.sh start|stop|status STATE_DIR | wait STATE_DIR JOBID... [--timeout S]"; }

[ $# -ge 2 ] || usage
cmd=$1
state=$(realpath -m "$2")
shift 2
conf=$state/slurm.conf
sock=$state/munge/munge.socket
marker=$state/.slurm_local
export SLURM_CONF=$conf

# alive PID NAME: PID runs and is NAME (not a zombie, not a reused pid).
alive() {
  local stat
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
  [ "$(cat "/proc/$1/comm" 2>/dev/null)" = "$2" ] || return 1
  stat=${stat##*) }
  [ "${stat%% *}" != Z ]
}

# The processes of this cluster that no pid file names: daemons, step
# daemons and job processes all carry SLURM_CONF=$conf in their environment
# (jobs: along with SLURM_JOB_ID; this script and its callers may carry
# SLURM_CONF too, so they are left out).
cluster_pids() {
  local f pid comm
  while IFS= read -r f; do
    pid=${f#/proc/}
    pid=${pid%/environ}
    if [ "$pid" = $$ ] || [ "$pid" = "$PPID" ]; then continue; fi
    comm=$(cat "/proc/$pid/comm" 2>/dev/null) || continue
    case "$comm" in
      slurmctld|slurmd|slurmstepd|slurmscriptd) ;;
      *) grep -qz '^SLURM_JOB_ID=' "$f" 2>/dev/null || continue ;;
    esac
    alive "$pid" "$comm" && echo "$pid"
  done < <(grep -lzxF "SLURM_CONF=$conf" /proc/[0-9]*/environ 2>/dev/null)
  return 0
}

# stop_pid PIDFILE NAME: SIGTERM, then wait up to 15 s, then SIGKILL.
stop_pid() {
  local pid i
  [ -f "$1" ] || return 0
  pid=$(cat "$1")
  alive "$pid" "$2" || { rm -f "$1"; return 0; }
  kill "$pid" 2>/dev/null || true
  for ((i = 0; i < 150; i++)); do
    alive "$pid" "$2" || { rm -f "$1"; return 0; }
    sleep 0.1
  done
  echo "slurm_local: $2 ($pid) did not exit on SIGTERM in 15 s, killing it" >&2
  kill -9 "$pid" 2>/dev/null || true
  rm -f "$1"
}

# fail REASON: one line, the daemons' last log lines, then stop what started.
fail() {
  echo "slurm_local: $*" >&2
  show_logs
  do_stop >/dev/null
  exit 1
}

show_logs() {
  local f
  for f in "$state/munge/munged.log" "$state/log/slurmctld.log" "$state/log/slurmd.log"; do
    [ -f "$f" ] || continue
    echo "--- last lines of $f" >&2
    tail -n 15 "$f" >&2
  done
}

# port_free PORT: nothing listens on it.
port_free() {
  if command -v ss >/dev/null; then
    [ -z "$(ss -Hltn "sport = :$1" 2>/dev/null)" ]
  else
    if (exec 3<> "/dev/tcp/127.0.0.1/$1") 2>/dev/null; then return 1; fi
  fi
}

do_stop() {
  local i pid pids steps jobs
  [ -d "$state" ] || { echo "slurm_local: nothing to stop in $state"; return 0; }
  # Jobs first: slurmd leaves its step daemons running when it stops.
  if [ -f "$state/run/slurmctld.pid" ] && alive "$(cat "$state/run/slurmctld.pid")" slurmctld; then
    mapfile -t jobs < <(squeue -h -o %F 2>/dev/null | sort -u)
    ((${#jobs[@]} == 0)) || scancel "${jobs[@]}" 2>/dev/null || true
    for ((i = 0; i < 150; i++)); do
      # A running step has a socket HOST_JOB.STEP in the spool folder.
      steps=$(find "$state/spool" -maxdepth 1 -type s -name '*_*.*' 2>/dev/null)
      [ -z "$(squeue -h -o %i 2>/dev/null)" ] && [ -z "$steps" ] && break
      sleep 0.1
    done
  fi
  stop_pid "$state/run/slurmd.pid" slurmd
  stop_pid "$state/run/slurmctld.pid" slurmctld
  # What no pid file names (a start cut short, a step daemon that outlived
  # its slurmd): SIGTERM (SIGKILL for step daemons, which ignore SIGTERM),
  # 5 s, then SIGKILL.
  pids=$(cluster_pids)
  if [ -n "$pids" ]; then
    echo "slurm_local: stopping leftover processes $(tr "\n" " " <<< "$pids")" >&2
    for pid in $pids; do
      if [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = slurmstepd ]; then
        kill -9 "$pid" 2>/dev/null || true
      else
        kill "$pid" 2>/dev/null || true
      fi
    done
    for ((i = 0; i < 50; i++)); do
      sleep 0.1
      pids=$(cluster_pids)
      [ -n "$pids" ] || break
    done
    # shellcheck disable=SC2086
    [ -z "$pids" ] || kill -9 $pids 2>/dev/null || true
  fi
  stop_pid "$state/munge/munged.pid" munged
  echo "slurm_local: stopped $state"
}

do_start() {
  local missing=() c f host cpus mem_mb kb ctld_port slurmd_port i node
  for c in munged mungekey munge unmunge slurmctld slurmd sinfo squeue sbatch srun scontrol scancel; do
    command -v "$c" >/dev/null || missing+=("$c")
  done
  ((${#missing[@]} == 0)) || die "missing ${missing[*]}: Debian packages slurm-wlm and munge (scripts/setup.sh installs them)"
  [ "$(id -u)" -eq 0 ] || die "must run as root (the cluster runs with SlurmUser=root)"
  if [ -e "$state" ] && [ ! -e "$marker" ] && [ -n "$(ls -A "$state")" ]; then
    die "$state is not empty and not a slurm_local state directory"
  fi
  for f in "$state/munge/munged.pid:munged" "$state/run/slurmctld.pid:slurmctld" "$state/run/slurmd.pid:slurmd"; do
    if [ -f "${f%%:*}" ] && alive "$(cat "${f%%:*}")" "${f##*:}"; then
      die "a cluster already runs in $state (slurm_local.sh stop $state first)"
    fi
  done
  # munged's socket path must fit in sockaddr_un (108 bytes).
  ((${#sock} < 100)) || die "STATE_DIR is too long for munge's socket path: $sock"

  # A fresh cluster each time (job ids from 1); only our own subfolders go.
  rm -rf "$state/munge" "$state/state" "$state/spool" "$state/log" "$state/run" "$state/env" "$conf"
  mkdir -p "$state"/{munge,state,spool,log,run}
  touch "$marker"
  # munged refuses a socket in a folder that not everyone may enter.
  chmod 755 "$state" "$state/munge"

  mungekey --create --keyfile="$state/munge/munge.key" 2>/dev/null ||
    { dd if=/dev/urandom of="$state/munge/munge.key" bs=1024 count=1 status=none && chmod 600 "$state/munge/munge.key"; }
  munged --socket="$sock" --key-file="$state/munge/munge.key" --pid-file="$state/munge/munged.pid" \
    --log-file="$state/munge/munged.log" --seed-file="$state/munge/munged.seed" ||
    fail "munged did not start"
  munge -n -S "$sock" | unmunge -S "$sock" >/dev/null 2>&1 ||
    fail "munged started but a credential does not round-trip on $sock"

  host=$(hostname -s)
  cpus=$(nproc)
  kb=$(awk '/^MemTotal:/ {print $2}' /proc/meminfo)
  mem_mb=$((kb * 9 / 10 / 1024))
  ctld_port=6817
  slurmd_port=6818
  for ((i = 0; i < 50; i++)); do
    port_free "$ctld_port" && port_free "$slurmd_port" && break
    ctld_port=$((16817 + 2 * i))
    slurmd_port=$((ctld_port + 1))
  done

  cat > "$conf" <<EOF
# Generated by scripts/slurm_local.sh start $state: a single-node cluster.
ClusterName=talkbench
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
StateSaveLocation=$state/state
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/run/slurmctld.pid
SlurmdPidFile=$state/run/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
MailProg=/bin/true
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
# A job whose dependency can never be met is cancelled, not left pending.
DependencyParameters=kill_invalid_depend
# Finished jobs stay in scontrol show job this long (there is no accounting).
MinJobAge=600
ReturnToService=2
# Each CPU declared a core, whatever the threads (so CR_Core gives one 1-CPU
# task per CPU), and the node kept usable when the hardware reads otherwise.
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus Boards=1 SocketsPerBoard=1 CoresPerSocket=$cpus ThreadsPerCore=1 RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  printf 'export SLURM_CONF=%q\n' "$conf" > "$state/env"

  slurmctld -f "$conf" || fail "slurmctld did not start"
  slurmd -f "$conf" -N "$host" || fail "slurmd did not start"

  local timeout_s=${TB_SLURM_START_TIMEOUT:-30} t0=$SECONDS
  node=""
  while ((SECONDS - t0 < timeout_s)); do
    node=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
    [ "$node" = idle ] && break
    sleep 0.2
  done
  [ "$node" = idle ] || fail "node $host is not idle after ${timeout_s} s (state: ${node:-no answer from slurmctld})"
  echo "slurm_local: up in $state: node $host, $cpus CPUs, $mem_mb MiB, ports $ctld_port/$slurmd_port; . $state/env"
}

do_status() {
  { [ -f "$state/run/slurmctld.pid" ] && alive "$(cat "$state/run/slurmctld.pid")" slurmctld; } ||
    die "no cluster runs in $state"
  sinfo
  squeue
}

# field NAME: the value of NAME=... in $line (one `scontrol -o` record).
field() { grep -oE "(^| )$1=[^ ]*" <<< "$line" | head -n 1 | sed "s/^ *$1=//"; }

# do_wait JOBID... [--timeout S]
do_wait() {
  local timeout_s=600 ids=() t0=$SECONDS busy line id st bad=0 out
  while [ $# -gt 0 ]; do
    case "$1" in
      --timeout) timeout_s=${2:?--timeout needs seconds}; shift 2 ;;
      *) ids+=("$1"); shift ;;
    esac
  done
  ((${#ids[@]})) || usage
  [ -f "$conf" ] || die "no cluster in $state"
  while :; do
    busy=0
    for id in "${ids[@]}"; do
      out=$(scontrol -o show job "$id" 2>/dev/null) || continue
      grep -qE 'JobState=(PENDING|RUNNING|CONFIGURING|COMPLETING|SUSPENDED|REQUEUED|REQUEUE_HOLD|REQUEUE_FED|RESIZING|SIGNALING|STAGE_OUT|STOPPED)( |$)' <<< "$out" && busy=1
    done
    ((busy)) || break
    if ((SECONDS - t0 >= timeout_s)); then
      echo "slurm_local: jobs ${ids[*]} still queued after $timeout_s s" >&2
      bad=1
      break
    fi
    sleep 0.5
  done
  for id in "${ids[@]}"; do
    if ! out=$(scontrol -o show job "$id" 2>/dev/null); then
      echo "$id UNKNOWN - -"
      bad=1
      continue
    fi
    # scontrol lists an array's tasks last first.
    out=$(while IFS= read -r line; do
      [ -n "$line" ] || continue
      id=$(field JobId)
      [ -z "$(field ArrayTaskId)" ] || id="$(field ArrayJobId)_$(field ArrayTaskId)"
      echo "$id $(field JobState) $(field ExitCode) $(field Reason)"
    done <<< "$out" | sort -V)
    echo "$out"
    while read -r id st _; do
      [ "$st" = COMPLETED ] || bad=1
    done <<< "$out"
  done
  return $bad
}

case "$cmd" in
  start) [ $# -eq 0 ] || usage; do_start ;;
  stop) [ $# -eq 0 ] || usage; do_stop ;;
  status) [ $# -eq 0 ] || usage; do_status ;;
  wait) do_wait "$@" ;;
  *) usage ;;
esac
