#!/usr/bin/env bash
# GPU stage: the MJX walk matrix after amputation with and without the posture adaptation (its
# acceptance.json also checks that the intact runs are identical with and without it), the
# intact MJX gait continuum with its figures and CSV (the largest difference per column to the
# committed results/mjx_continuum/summary.csv is logged: the gait columns should agree, the
# stability_* / frac_unstable columns change with the corrected MJX stability margin), and one
# EGL render of an L3 amputee.
#
# Expected wall time on one H100: about 4 min (walk matrix 22 masks × 4 velocities × 32 postures
# × 2 conditions = 5,632 runs × 30 s ≈ 90–120 s at the 10k sweep's 60–100 runs/s, continuum
# 128 runs × 60 s ≈ 60 s, render ≈ 30 s, compiles included).
#
# Usage (from the repository root):
#     OUT=/some/dir bash sweeps/gpu/mjx_amputation.sh [--small]
# --small runs the same code on a CPU (tiny sizes, the numbers mean nothing): three MJX compiles,
# about 3 min on 2 idle cores, more on a loaded machine.
# Needs imageio and imageio-ffmpeg for the MP4 (project dependencies; bring their wheels where
# the machine has no index); without them the render stage still writes its filmstrip PNG and
# says why the MP4 is missing.
# Writes into $OUT: mjx_amputation.log (summary: acceptance numbers, continuum check, timings)
# and mjx_amputation.tar.gz (matrix CSVs, acceptance.json, figures, continuum summary, render).
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORK=${WORK:-/tmp/mjx_amputation}
rm -rf "$WORK" && mkdir -p "$WORK"
LOG="$OUT/mjx_amputation.log"

if [[ "${1:-}" == "--small" ]]; then
    MATRIX=(--velocities 0.1,0.4 --seeds 1 --duration 0.6 --transient 0.2 --chunk 44)
    CONT=(--velocities 0.05,0.75 --seeds 1 --duration 0.6 --transient 0.2 --chunk 2)
    RENDER=(--duration 0.4 --fps 10 --width 160 --height 120)
    export JAX_PLATFORMS=cpu MUJOCO_GL=${MUJOCO_GL:-osmesa}
else
    MATRIX=(--velocities 0.1:0.4:4 --seeds 32 --duration 30 --transient 5)
    CONT=(--seeds 8 --duration 60 --transient 10 --chunk 128)
    RENDER=(--duration 8 --fps 25 --width 640 --height 480)
    export MUJOCO_GL=${MUJOCO_GL:-egl}
fi

stage() {  # stage NAME SECONDS command...: log its wall time and exit status
    local name=$1 limit=$2 t0=$SECONDS
    shift 2
    echo "== $name (limit ${limit} s)"
    timeout "$limit" "$@"
    echo "== $name: exit $?, $((SECONDS - t0)) s"
}

{
    date -u
    python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__, jax.devices())"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null
    git log -1 --format='commit %H %s' 2>/dev/null
    stage "walk matrix (sweeps/mjx_amputation.py)" 400 \
        python3 sweeps/mjx_amputation.py --no-progress --out "$WORK/matrix" "${MATRIX[@]}"
    stage "intact MJX continuum (walknet sweep velocity --body mjx)" 200 \
        python3 -m walknet_jax.cli sweep velocity --body mjx --preset tuned_mjx --no-progress \
        --out "$WORK/mjx_continuum" "${CONT[@]}"
    if [[ "${1:-}" != "--small" ]]; then
        echo "== intact continuum vs the committed results/mjx_continuum/summary.csv"
        python3 - "$WORK/mjx_continuum/summary.csv" results/mjx_continuum/summary.csv <<'PY'
import sys
import numpy as np, pandas as pd
new, old = (pd.read_csv(p) for p in sys.argv[1:3])
num = [c for c in new.columns if c in old.columns and new[c].dtype.kind in "fib"]
diff = {c: float(np.nanmax(np.abs(new[c].to_numpy(float) - old[c].to_numpy(float)))) for c in num}
print("largest |new - committed| per column:", {c: d for c, d in diff.items() if d > 0} or "none")
PY
    fi
    stage "EGL render of an L3 amputee (walknet render)" 150 \
        python3 -m walknet_jax.cli render --body mjx --velocity 0.3 --mask L3 \
        --out "$WORK/render/walk_L3.mp4" "${RENDER[@]}"
    echo "== acceptance"
    cat "$WORK/matrix/acceptance.json" 2>/dev/null
    date -u
} > "$LOG" 2>&1
find "$WORK" -name '*.zarr' -prune -o -type f -print | sed "s|$WORK/||" > "$WORK/manifest.txt"
tar -C "$WORK" --exclude='*.zarr' -czf "$OUT/mjx_amputation.tar.gz" .
echo "done; $(wc -l < "$WORK/manifest.txt") files in mjx_amputation.tar.gz" >> "$LOG"
