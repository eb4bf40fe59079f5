#!/usr/bin/env bash
# Gradient fits against gradient-free ones on the GPU, side by side in one process:
# best hard-controller loss vs wall time of CMA-ES, Adam + ES and Adam + mix (the straight-
# through gradient as a control variate of ES) on the 6-parameter fly problem and the
# 24-parameter edge problem (64 noise seeds x 15 s per loss call), same start, same device,
# a wall budget per method counted after its first (compiling) iteration; then every method's
# best point on the hard controller with unseen seeds (walknet_jax/fit/race.py).
#
# Expected wall time on one H100: about 5.5 minutes (budgets 3 x 15 s + 3 x 35 s, about
# 3 minutes of compilation for six programs, data and validation rollouts ~20 s).
# Usage:  OUT=/some/dir bash sweeps/gpu/fit_compare.sh [--small]
# --small runs the same code with tiny sizes and 2 s budgets on a CPU (about 8 minutes on the
# project's loaded 2-core CPU, nearly all of it compilation).
# Writes $OUT/fit_compare_summary.txt (log + table) and $OUT/fit_compare.tar.gz (JSON, figure).
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORK=${WORK:-/tmp/fit_compare}
rm -rf "$WORK" && mkdir -p "$WORK"
LOG="$OUT/fit_compare_summary.txt"

if [[ "${1:-}" == "--small" ]]; then
    ARGS=(--small --budget-fly 2 --budget-edges 2)
    LIMIT=1200
else
    ARGS=(--budget-fly 15 --budget-edges 35 --edge-seeds 64 --edge-duration 15)
    LIMIT=345
fi

{
    date -u
    python3 -c "import jax; print('jax', jax.__version__, jax.devices())"
    nvidia-smi --query-gpu=name,memory.total --format=csv,noheader 2>/dev/null
    git log -1 --format='commit %H %s' 2>/dev/null
    echo "== fit race: fly (6 parameters) and edges (24 parameters)"
    timeout "$LIMIT" python3 -m walknet_jax.fit.race --out "$WORK" --label gpu \
        --methods cma,es,mix "${ARGS[@]}"
    echo "== summary"
    python3 -m walknet_jax.fit.race --summary "$WORK/race_gpu.json"
    date -u
} 2>&1 | tee "$LOG" "$WORK/fit_compare.log"

tar -czf "$OUT/fit_compare.tar.gz" -C "$WORK" . 2>/dev/null
echo "wrote $LOG and $OUT/fit_compare.tar.gz"
