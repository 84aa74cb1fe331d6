#!/bin/bash
# A simrun parameter sweep as a Slurm job array: each array task runs its own slice of the
# grid (simrun reads SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT) into OUT/parts/.
#
#   sbatch --array=0-3 examples/sweep.sbatch out/big --damping 0.01:1:log10 --step-size 0.1:1:10
#   # when all tasks are done:
#   simrun sweep merge out/big
#
# Every task must be given the same sweep flags. SIMRUN names the binary (default: simrun on
# PATH); each task uses the CPUs Slurm gave it.
#SBATCH --job-name=simrun-sweep
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: sbatch --array=0-N examples/sweep.sbatch OUT_DIR [simrun sweep flags...]" >&2
  exit 2
fi
out=$1
shift
exec "${SIMRUN:-simrun}" sweep --out "$out" --jobs "${SLURM_CPUS_PER_TASK:-1}" "$@"
