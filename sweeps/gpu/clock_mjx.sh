#!/usr/bin/env bash
# Re-measure on MJX (GPU) what the integer step clock changes: the tuned_mjx gait continuum as
# sweeps/gpu_session.sh runs it (16 velocities 0.05-0.75 m/s x 8 start postures x 60 s, first
# 10 s discarded), tabulated beside the committed float-clock run (results/mjx_continuum/), and
# the kinematic throughput on the GPU for tuned (34 units, primitives compiled out) and
# hector2021 (64 units with Hector's motor primitives) at 4,096 and 65,536 configurations.
#
# Expected wall time on an H100: about 5 min (continuum ~2 min incl. compile, H200 took 58 s for
# the 128 runs; two kinematic benchmarks ~1 min each). --small: same code, ~1-2 min on a CPU.
# Usage:
#     OUT=/some/dir bash sweeps/gpu/clock_mjx.sh [--small]
# Writes $OUT/clock_mjx_summary.md (the before/after table and the throughputs) and
# $OUT/clock_mjx.tar.gz (summary.csv, figures, logs, benchmark JSON; no zarr).
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORK=${WORK:-/tmp/clock_mjx}
rm -rf "$WORK" && mkdir -p "$WORK"
LOG="$WORK/clock_mjx.log"
SUMMARY="$OUT/clock_mjx_summary.md"

if [[ "${1:-}" == "--small" ]]; then
    CONT=(--velocities 0.05,0.75 --seeds 2 --duration 2 --transient 0.5)
    BENCH=(--batch 64 --duration 0.2)
else
    CONT=(--seeds 8 --duration 60 --transient 10 --chunk 128)
    BENCH=(--batch 4096,65536 --duration 2)
fi

{
    date -u
    python3 -c "import jax, mujoco; print(jax.__version__, mujoco.__version__, jax.devices())"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null
    git -C "$PWD" log -1 --format='commit %H %s' 2>/dev/null
    echo "== MJX velocity continuum, tuned_mjx (integer step clock)"
    timeout 300 python3 -m walknet_jax.cli sweep velocity --body mjx --preset tuned_mjx \
        --no-progress --out "$WORK/mjx_continuum" "${CONT[@]}"
    echo "== before (results/mjx_continuum, float clock) / after"
    timeout 60 python3 sweeps/research/continuum_reference.py \
        --summaries "float_clock=results/mjx_continuum/summary.csv,step_clock=$WORK/mjx_continuum/summary.csv" \
        --table "$WORK/mjx_continuum_before_after.md"
    for preset in tuned hector2021; do
        echo "== walknet bench --body kinematic --preset $preset (GPU)"
        timeout 150 python3 -m walknet_jax.cli bench --body kinematic --preset "$preset" --json \
            "${BENCH[@]}" > "$WORK/bench_kinematic_$preset.json"
        cat "$WORK/bench_kinematic_$preset.json"
    done
    date -u
} > "$LOG" 2>&1

{
    echo "# clock_mjx ($(date -u +%F), $(git -C "$PWD" log -1 --format=%h 2>/dev/null))"
    echo
    echo "## tuned_mjx continuum on MJX: float clock (committed) vs step clock"
    echo
    cat "$WORK/mjx_continuum_before_after.md" 2>/dev/null || echo "(continuum stage failed; see log)"
    echo
    echo "## kinematic throughput on the GPU (walknet bench --json)"
    for preset in tuned hector2021; do
        echo
        echo "$preset: $(tr -d '\n' < "$WORK/bench_kinematic_$preset.json" 2>/dev/null | cut -c1-600)"
    done
} > "$SUMMARY"
find "$WORK" -name '*.zarr' -prune -o -type f -print | sed "s|$WORK/||" > "$WORK/manifest.txt"
tar -C "$WORK" --exclude='*.zarr' -czf "$OUT/clock_mjx.tar.gz" .
echo "done; $(wc -l < "$WORK/manifest.txt") files in clock_mjx.tar.gz" >> "$SUMMARY"
