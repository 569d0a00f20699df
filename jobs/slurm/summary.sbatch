#!/bin/bash
# Summary of a sweep after its job array (submitted by submit-sweep with
# --dependency=afterok:<array job>): tools/icepd-summary SWEEP_DIR, which analyses any case
# still lacking analysis.json and writes summary.csv, table1.md and figures/.
#SBATCH --job-name=icepd-summary
#SBATCH --ntasks=1
set -u
: "${ICEPD_SOURCE_DIR:?set by submit-sweep}" "${ICEPD_SWEEP_DIR:?set by submit-sweep}"
exec /usr/bin/python3 "$ICEPD_SOURCE_DIR/tools/icepd-summary" "$ICEPD_SWEEP_DIR"
