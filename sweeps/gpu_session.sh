#!/usr/bin/env bash
# The GPU runs behind the numbers in results/benchmarks.md and results/mjx_10k/ (MJX body,
# sweep engine, throughput).
#
# Written for an H100/H200 (one call, so all timings share a machine). Usage:
#     OUT=/some/dir bash sweeps/gpu_session.sh [--small]
# Each stage has its own time limit so the archive is written even if one overruns.
# --small shrinks every run so the script can be checked on a CPU in a minute.
# Everything lands in $OUT: gpu_session.log, results.tar.gz (mjx_10k outputs, the MJX velocity
# continuum figures and summary, benchmark JSON and plot) and bench_mjx.json.
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
export PYTHONUNBUFFERED=1
WORK=${WORK:-/tmp/walknet_gpu}
rm -rf "$WORK" && mkdir -p "$WORK"
LOG="$OUT/gpu_session.log"

if [[ "${1:-}" == "--small" ]]; then
    TEN_K=(--velocities 0.1,0.6 --seeds 1 --duration 1 --transient 0.2 --chunk 64)
    CONT=(--velocities 0.05,0.75 --seeds 2 --duration 2 --transient 0.5)
    BENCH_MJX=(--batch 8 --duration 0.1)
    BENCH_KIN=(--batch 64 --duration 0.2)
else
    TEN_K=(--duration 30 --transient 5 --chunk 10296)
    CONT=(--seeds 8 --duration 60 --transient 10 --chunk 128)
    BENCH_MJX=(--batch 1024,8192,65536 --duration 1)
    BENCH_KIN=(--batch 4096,65536 --duration 2)
fi

{
    date -u
    python3 -c "import jax, mujoco; print(jax.__version__, mujoco.__version__, jax.devices())"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null
    git -C "$PWD" log -1 --format='commit %H %s' 2>/dev/null
    echo "== 10k MJX sweep: velocity x masks x rule gains x postures, tuned_mjx"
    timeout 250 /usr/bin/time -v python3 sweeps/mjx_10k.py --preset tuned_mjx --out "$WORK/mjx_10k" \
        --benchmarks "$WORK/mjx_10k/benchmarks_row.md" "${TEN_K[@]}" 2>&1 \
        | grep -v -E '^\s+(Page|Volun|Invol|Swaps|File|Socket|Signals|Average|Exit|Minor|Major)'
    echo "== MJX velocity continuum, tuned_mjx"
    timeout 110 python3 -m walknet_jax.cli sweep velocity --body mjx --preset tuned_mjx --no-progress \
        --out "$WORK/mjx_continuum" "${CONT[@]}"
    echo "== walknet bench --body mjx"
    timeout 130 python3 -m walknet_jax.cli bench --body mjx --preset tuned_mjx --json \
        --plot "$WORK/throughput_mjx.png" "${BENCH_MJX[@]}" > "$OUT/bench_mjx.json"
    cat "$OUT/bench_mjx.json"
    echo "== walknet bench --body kinematic on the GPU"
    timeout 50 python3 -m walknet_jax.cli bench --body kinematic --json "${BENCH_KIN[@]}" \
        > "$WORK/bench_kinematic_gpu.json"
    cat "$WORK/bench_kinematic_gpu.json"
    date -u
} > "$LOG" 2>&1
cp "$OUT/bench_mjx.json" "$WORK/" 2>/dev/null
find "$WORK" -name '*.zarr' -prune -o -type f -print | sed "s|$WORK/||" > "$WORK/manifest.txt"
tar -C "$WORK" --exclude='*.zarr' -czf "$OUT/results.tar.gz" .
echo "done; $(wc -l < "$WORK/manifest.txt") files in results.tar.gz" >> "$LOG"
