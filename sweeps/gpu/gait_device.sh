#!/usr/bin/env bash
# Compiled gait summary on the GPU: per-run cost at engine-sized chunks and agreement with numpy.
#
# Expected wall time on one H100: about 4 minutes (benchmark ~2 min: synthetic records of
# 4,096 / 16,384 / 65,536 runs × 3,000 samples, one compile each; test file ~2 min).
# Usage:  OUT=/some/dir bash sweeps/gpu/gait_device.sh [--small]
# --small runs the same code on a CPU in about a minute (one small batch, the quick test only).
# Writes $OUT/gait_device_summary.txt (log) and $OUT/gait_device.tar.gz (JSON + logs).
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORK=${WORK:-/tmp/gait_device}
rm -rf "$WORK" && mkdir -p "$WORK"
LOG="$OUT/gait_device_summary.txt"

if [[ "${1:-}" == "--small" ]]; then
    DEFAULT=(--lengths 500 --batches 16 --numpy-runs 8 --repeats 1)
    LOSSLESS=(--lengths 500 --batches 16 --numpy-runs 8 --repeats 1)
    TESTS=(-k columns)
else
    DEFAULT=(--lengths 3000 --batches 4096,16384,65536 --numpy-runs 64 --repeats 5)
    LOSSLESS=(--lengths 3000 --batches 4096 --numpy-runs 64 --repeats 5)
    TESTS=()
fi

{
    date -u
    python3 -c "import jax; print('jax', jax.__version__, jax.devices())"
    nvidia-smi --query-gpu=name,memory.total --format=csv,noheader 2>/dev/null
    git log -1 --format='commit %H %s' 2>/dev/null
    echo "== default buffers"
    timeout 300 python3 sweeps/benchmark_gait.py "${DEFAULT[@]}" --json "$WORK/default.json"
    echo "== lossless buffers"
    timeout 150 python3 sweeps/benchmark_gait.py --capacity lossless "${LOSSLESS[@]}" \
        --json "$WORK/lossless.json"
    echo "== device vs numpy test file on this backend"
    timeout 300 python3 -m pytest -q -p no:cacheprovider tests/analysis/test_gait_device.py \
        "${TESTS[@]}"
    date -u
} 2>&1 | tee "$LOG" "$WORK/gait_device.log"

tar -czf "$OUT/gait_device.tar.gz" -C "$WORK" . 2>/dev/null
echo "wrote $LOG and $OUT/gait_device.tar.gz"
