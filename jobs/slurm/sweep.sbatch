#!/bin/bash
# Slurm job array over the cases of a sweep: task i runs line i+1 of SWEEP_DIR/cases.txt
# with jobs/run-case into SWEEP_DIR/<case>/out (skipped if its run.json exists).
# Submit with jobs/slurm/submit-sweep, which sets --array, --ntasks (ranks), --time,
# --partition and exports:
#   ICEPD_SOURCE_DIR  repository (the script runs from Slurm's spool copy)
#   ICEPD_SWEEP_DIR   sweep directory
#   ICEPD_BIN         solver binary (absolute)
#   ICEPD_MPIEXEC     launcher inside the job: "srun" (default) or "mpirun ..."
#SBATCH --job-name=icepd-sweep
#SBATCH --nodes=1
set -u -o pipefail
: "${ICEPD_SOURCE_DIR:?set by submit-sweep}" "${ICEPD_SWEEP_DIR:?set by submit-sweep}"
: "${SLURM_ARRAY_TASK_ID:?sweep.sbatch must run as a job array task (sbatch --array)}"
n=$((SLURM_ARRAY_TASK_ID + 1))
case_name=$(grep -v '^[[:space:]]*\(#\|$\)' "$ICEPD_SWEEP_DIR/cases.txt" | sed -n "${n}p")
if [ -z "$case_name" ]; then
  echo "sweep.sbatch: no case number $SLURM_ARRAY_TASK_ID in $ICEPD_SWEEP_DIR/cases.txt" >&2
  exit 2
fi
export ICEPD_MPIEXEC=${ICEPD_MPIEXEC:-srun}
ranks=${ICEPD_RANKS:-${SLURM_NTASKS:-1}}
echo "sweep.sbatch: job ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID} on $(hostname): $case_name, $ranks rank(s), launcher '$ICEPD_MPIEXEC'"
exec "$ICEPD_SOURCE_DIR/jobs/run-case" "$ICEPD_SWEEP_DIR/$case_name" --ranks "$ranks"
