#!/usr/bin/env bash
# Stop the test cluster that up.sh started: cancel its jobs, then stop slurmd, slurmctld and
# munged by their pidfiles in $EVOGEN_SLURM_DIR (default /tmp/evogen-slurm). Idempotent.
set -euo pipefail

dir=${EVOGEN_SLURM_DIR:-/tmp/evogen-slurm}
export SLURM_CONF=$dir/etc/slurm.conf

stop() {  # pidfile: TERM, wait up to 10 s, then KILL
  local pidfile=$1 pid
  [ -s "$pidfile" ] || return 0
  pid=$(cat "$pidfile")
  if kill "$pid" 2>/dev/null; then
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
    kill -KILL "$pid" 2>/dev/null || true
  fi
  rm -f "$pidfile"
}

# Jobs first: slurmstepd outlives slurmd, and would keep running the jobs' processes.
if [ -s "$dir/run/slurmctld.pid" ] && kill -0 "$(cat "$dir/run/slurmctld.pid")" 2>/dev/null; then
  mapfile -t jobs < <(squeue -h -o %i 2>/dev/null || true)
  [ ${#jobs[@]} -eq 0 ] || scancel "${jobs[@]}" 2>/dev/null || true
  for _ in $(seq 50); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 0.2; done
fi
stop "$dir/run/slurmd.pid"
stop "$dir/run/slurmctld.pid"
stop "$dir/munge/munged.pid"
echo "SLURM test cluster in $dir stopped"
