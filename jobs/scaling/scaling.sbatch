#!/bin/bash
# One case of a scaling study on Slurm (submitted by jobs/scaling/submit-scaling with
# --ntasks=R): jobs/scaling/run-scaling MODE --only-ranks R inside the allocation, launched with
# ICEPD_MPIEXEC (default "srun"; Debian's Open MPI needs "srun --mpi=pmix", see docs/sweeps.md).
# Exported by submit-scaling: ICEPD_SOURCE_DIR, ICEPD_SCALING_MODE, ICEPD_SCALING_DIR,
# ICEPD_SCALING_ARGS (extra run-scaling options, e.g. --steps 200 --set ...), ICEPD_BIN.
#SBATCH --job-name=icepd-scaling
#SBATCH --exclusive
set -u -o pipefail
: "${ICEPD_SOURCE_DIR:?set by submit-scaling}" "${ICEPD_SCALING_MODE:?}" "${ICEPD_SCALING_DIR:?}"
: "${SLURM_NTASKS:?scaling.sbatch must run under sbatch --ntasks=R}"
# shellcheck disable=SC2086  # ICEPD_SCALING_ARGS is a word list by design
exec /usr/bin/python3 "$ICEPD_SOURCE_DIR/jobs/scaling/run-scaling" "$ICEPD_SCALING_MODE" \
  --out "$ICEPD_SCALING_DIR" --only-ranks "$SLURM_NTASKS" \
  --launcher "${ICEPD_MPIEXEC:-srun}" ${ICEPD_SCALING_ARGS:-}
