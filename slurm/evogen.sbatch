#!/usr/bin/env bash
# One evogen-dist run as a SLURM job that survives time limits and preemption:
#
#   sbatch [sbatch options] slurm/evogen.sbatch [hydra overrides]
#       run file runs/slurm-<jobid>/run.h5 (or the run.path= given), log slurm-evogen-<jobid>.out
#   sbatch --array=0-5 --output=DIR/task-%a.log slurm/sweep.sbatch DIR/sweep.txt
#       (sweep.sbatch is this file) array task i runs line i of the sweep file (see
#       `evogen-sweep`): run file DIR/task-<i>.h5, its overrides in DIR/task-<i>.overrides
#
# If the run file exists the job resumes it (resume=FILE), else starts it (run.path=FILE).
# SLURM sends USR1 to this shell 120 s before the time limit (--signal); the shell passes it
# (and TERM) on to the ranks, rank 0 finishes the generation in flight, flushes the run file
# and exits 75; the job then requeues itself and resumes from the file. A job that SLURM
# itself requeues (preemption, --requeue) or that a user cancels is left to SLURM.
# docs/slurm.md has the details.
#
# Environment (exported at sbatch time, as SLURM passes the submitting shell's environment):
#   EVOGEN_CMD       program (default: evogen-dist)
#   EVOGEN_LAUNCH    srun (default) | mpiexec: how the ranks start inside the allocation
#   EVOGEN_SRUN_MPI  srun's --mpi plugin (default pmi2; pmix for a PMIx build of MPI)
#   EVOGEN_RUNS      folder of single runs' folders (default: runs, in the submit folder)
#   EVOGEN_MAX_REQUEUES  give up after this many self-requeues (default 20)
#
#SBATCH --job-name=evogen
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --signal=B:USR1@120
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail

me=evogen.sbatch
job=${SLURM_JOB_ID:?"$me: run me with sbatch"}
read -ra cmd <<< "${EVOGEN_CMD:-evogen-dist}"
finish() {  # the last line of every job's log (evogen-sweep status reads it)
  echo "$me: job $job exit $1${2:+ ($2)}"
  exit "$1"
}

# The run file and the overrides of a new run.
if [ -n "${SLURM_ARRAY_TASK_ID:-}" ] && [ $# -eq 1 ] && [ -f "$1" ]; then
  task=$(evogen-sweep task "$1" "$SLURM_ARRAY_TASK_ID") || finish $?  # run file, overrides
  mapfile -t overrides <<< "$task"
  run=${overrides[0]}
  overrides=("${overrides[@]:1}")
else
  id=$job
  [ -z "${SLURM_ARRAY_JOB_ID:-}" ] || id=${SLURM_ARRAY_JOB_ID}_$SLURM_ARRAY_TASK_ID
  run=${EVOGEN_RUNS:-runs}/slurm-$id/run.h5
  overrides=()
  for arg in "$@"; do
    case $arg in
      run.path=*) run=${arg#run.path=} ;;
      *) overrides+=("$arg") ;;
    esac
  done
fi
mkdir -p "$(dirname "$run")"

# One BLAS/OpenMP thread per rank; more CPUs per task go to the simulation's own threads.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONUNBUFFERED=1
cpus=${SLURM_CPUS_PER_TASK:-1}
if [ "$cpus" -gt 1 ] && [[ " ${overrides[*]:-} " != *" sim.threads="* ]]; then
  overrides+=("sim.threads=$cpus")
fi

case ${EVOGEN_LAUNCH:-srun} in
  srun) launch=(srun --mpi="${EVOGEN_SRUN_MPI:-pmi2}" --kill-on-bad-exit=1 --ntasks="$SLURM_NTASKS"
              --cpus-per-task="$cpus") ;;
  mpiexec) launch=(mpiexec -n "$SLURM_NTASKS") ;;
  *) echo "$me: error: EVOGEN_LAUNCH: expected srun or mpiexec, got $EVOGEN_LAUNCH"; finish 2 ;;
esac
# Hydra's own output (config, log) beside the run file, not in a shared outputs/<time>/.
hydra=()
[[ " ${overrides[*]:-} " == *" hydra.run.dir="* ]] || hydra=("hydra.run.dir=${run%.h5}.hydra")
if [ -e "$run" ]; then
  args=("resume=$run" "${hydra[@]}")
else
  args=("run.path=$run" "${hydra[@]}" "${overrides[@]}")
fi

echo "$me: job $job (restart ${SLURM_RESTART_COUNT:-0}) on $SLURM_JOB_NODELIST:" \
  "${launch[*]} ${cmd[*]} ${args[*]}"
child=
signalled=
forwarded=
# shellcheck disable=SC2317  # called by the traps
pass_on() {  # a signal for this shell: hand it to the launcher, which hands it to the ranks
  signalled=$1 forwarded=$1
  echo "$me: SIG$1, passing it to the ranks"
  [ -z "$child" ] || kill -s "$1" "$child" 2>/dev/null || true
}
trap 'pass_on USR1' USR1
trap 'pass_on TERM' TERM
"${launch[@]}" "${cmd[@]}" "${args[@]}" &
child=$!
[ -z "$signalled" ] || kill -s "$signalled" "$child"  # one that came before the launch
status=0
wait "$child" || status=$?
while [ -n "$signalled" ]; do  # a trapped signal interrupts `wait`: wait for the real exit
  signalled=
  status=0
  wait "$child" || status=$?
done

requeue=
if [ "$status" -gt 128 ] && [ -n "$forwarded" ]; then
  # Our signal came before the ranks' handlers were set or after they were reset (start-up,
  # shut-down): the run file is as resumable as after exit 75.
  echo "$me: the ranks died of the signal passed on; resuming as after exit 75"
  status=75
fi
if [ "$status" = 75 ]; then
  state=$(scontrol show job "$job" | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p') || state=unknown
  if [ "$state" != RUNNING ]; then  # cancelled, timed out, preempted: SLURM decides
    requeue="left to SLURM (job state $state)"
  elif [ "${SLURM_RESTART_COUNT:-0}" -ge "${EVOGEN_MAX_REQUEUES:-20}" ]; then
    requeue="not requeued: ${SLURM_RESTART_COUNT} restarts already"
  elif scontrol requeue "$job"; then
    requeue="requeued"
  else
    requeue="requeue failed"
  fi
fi
finish "$status" "$requeue"
