#!/bin/bash
# Run one icepd scene to completion across as many Slurm jobs as it takes. Each job runs until
# 2 minutes before its wall-time limit, when Slurm sends SIGUSR1 to this script (--signal=B:...):
# the script forwards it to icepd, which writes a checkpoint and exits with status 75; the script
# then submits itself again, and the next job continues with --restart latest. The chain ends
# when run.json appears in the output directory (the run finished), when icepd fails for any
# other reason, or after ICEPD_CHAIN_MAX jobs (default 20).
#
#   sbatch [--time=...] [--ntasks=...] jobs/slurm/chain.sbatch SCENE.yaml OUTPUT_DIR [icepd args]
#
# Environment: ICEPD (default: icepd on PATH), ICEPD_LAUNCH (default: srun --mpi=pmix, empty = none; Debian's
# Open MPI lacks Slurm's PMI, docs/sweeps.md), ICEPD_SBATCH (default: sbatch), ICEPD_CHAIN_MAX.
#SBATCH --job-name=icepd-chain
#SBATCH --signal=B:USR1@120
#SBATCH --open-mode=append
#SBATCH --output=icepd-chain-%j.out
set -uo pipefail

if [ $# -lt 2 ]; then
  echo "usage: sbatch chain.sbatch SCENE.yaml OUTPUT_DIR [icepd run arguments]" >&2
  exit 2
fi
scene=$1
out=$2
shift 2
icepd=${ICEPD:-icepd}
read -r -a launch <<<"${ICEPD_LAUNCH-srun --mpi=pmix}" # empty: no launcher
read -r -a submit <<<"${ICEPD_SBATCH:-sbatch}"
count=${ICEPD_CHAIN_COUNT:-1}
max=${ICEPD_CHAIN_MAX:-20}
# The script as submitted (Slurm runs a spooled copy, so $0 is not it).
self=${ICEPD_CHAIN_SCRIPT:-$(readlink -f "${BASH_SOURCE[0]}")}

if [ -f "$out/run.json" ]; then
  echo "chain: $out/run.json exists: the run is complete"
  exit 0
fi
restart=()
if compgen -G "$out/checkpoint-*.h5" >/dev/null; then
  restart=(--restart latest)
fi
echo "chain: job $count/$max: ${launch[*]} $icepd run $scene -o $out ${restart[*]} $*"
"${launch[@]}" "$icepd" run "$scene" -o "$out" "${restart[@]}" "$@" &
child=$!
# Forward the wall-time warning to the run (srun passes it on to every task).
trap 'echo "chain: wall-time warning, asking icepd to checkpoint"; kill -USR1 "$child" 2>/dev/null' USR1 TERM
while true; do
  wait "$child"
  rc=$?
  # wait returns early (status > 128) when a trapped signal arrives; keep waiting for the run.
  if kill -0 "$child" 2>/dev/null; then continue; fi
  break
done
trap - USR1 TERM

if [ -f "$out/run.json" ]; then
  echo "chain: run complete after $count job(s)"
  exit 0
fi
if [ "$rc" -ne 75 ]; then
  echo "chain: icepd failed with status $rc; not resubmitting" >&2
  exit "$rc"
fi
if [ "$count" -ge "$max" ]; then
  echo "chain: stopped after $count jobs (ICEPD_CHAIN_MAX); resubmit by hand to continue" >&2
  exit 75
fi
# The next job asks for what this one had (options given to the first sbatch are not in the
# script) and starts only after this one has ended.
opts=(--export=ALL)
[ -n "${SLURM_JOB_ID:-}" ] && opts+=(--dependency="afterany:$SLURM_JOB_ID")
[ -n "${SLURM_NTASKS:-}" ] && opts+=(--ntasks="$SLURM_NTASKS")
[ -n "${SLURM_JOB_NUM_NODES:-}" ] && opts+=(--nodes="$SLURM_JOB_NUM_NODES")
[ -n "${SLURM_JOB_PARTITION:-}" ] && opts+=(--partition="$SLURM_JOB_PARTITION")
if [ -n "${SLURM_JOB_ID:-}" ]; then
  limit=$(squeue -h -j "$SLURM_JOB_ID" -o %l 2>/dev/null || true)
  [ -n "$limit" ] && [ "$limit" != "UNLIMITED" ] && opts+=(--time="$limit")
fi
echo "chain: checkpointed; submitting job $((count + 1))"
ICEPD_CHAIN_COUNT=$((count + 1)) ICEPD_CHAIN_SCRIPT="$self" \
  "${submit[@]}" "${opts[@]}" "$self" "$scene" "$out" "$@"
