#!/bin/bash
# Renders an animation as a Slurm job array: each task renders the frames f with
# f % N == K, where dynray computes K = (SLURM_ARRAY_TASK_ID - MIN) / STEP and
# N = (MAX - MIN) / STEP + 1 from Slurm's SLURM_ARRAY_TASK_MIN/MAX/STEP, so any range works
# (--array=1-8, 0-15:2, ...; lists like 1,4,9 are refused). Reruns of the array resume: frames
# whose EXR (and PNG) are complete are skipped, incomplete ones are rendered again.
#
#   sbatch --array=1-8 examples/slurm/render.sbatch scene.glb out
#
#SBATCH --job-name=dynray
#SBATCH --cpus-per-task=4
#SBATCH --output=dynray_%A_%a.log
set -euo pipefail
scene=${1:?scene file}
out=${2:-out}
dynray render "$scene" --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out/frame_####.exr"
