#!/usr/bin/env bash
# The steps of docs/gpu.md ("On a GPU") on a GPU machine: does the [cuda] / [cuda13] extra resolve
# against the installed JAX, do `walknet --version` / `walknet info` name the GPU and its memory,
# what `walknet bench` measures there, and does a first MJX run, a small sweep and `walknet plot`
# work with the default options.
#
#     OUT=/some/dir bash sweeps/gpu/gpu_install_check.sh [--small]
#
# Expected wall time on an H100: about 3 min (mostly compilation: the MJX bench's two programs,
# the 10-s MJX run, the kinematic sweep). --small runs the same commands at tiny sizes on a
# CPU: 5-16 min on the shared 2-core machine (16 at load 13; MJX compilation dominates).
# Writes $OUT/gpu_check.log (everything printed, each step's exit status) and
# $OUT/gpu_check.tar.gz (info.json, bench JSON, the MJX run's summary.json and footfall, the
# sweep's summary.csv, the four plots).
# Offline machines: the install step checks whether the installed distributions satisfy the
# [cuda] / [cuda13] extras (sweeps/gpu/check_extras.py) instead of installing; the commands then
# run the checkout as `python3 -m walknet_jax.cli` (the same program as `walknet`).
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
cd "$(dirname "$0")/../.."
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORK=${WORK:-/tmp/gpu_check}
rm -rf "$WORK" && mkdir -p "$WORK" "$OUT"
LOG="$OUT/gpu_check.log"
W=(python3 -m walknet_jax.cli)

if [[ "${1:-}" == "--small" ]]; then
    BENCH_KIN=(--batch 64 --duration 0.2)
    BENCH_MJX=(--batch 8 --duration 0.1)
    RUN_S=2
    SWEEP='{"name": "check", "duration": 4.0, "transient": 1.0, "velocities": [0.2, 0.6],
            "masks": ["", "L2"], "seeds": 1, "axes": [{"path": "rules.gain[2]", "values": [0.5, 1.0]}]}'
else
    BENCH_KIN=(--batch 4096,65536 --duration 2)
    BENCH_MJX=(--batch 8192 --duration 1)
    RUN_S=10
    SWEEP='{"name": "check", "duration": 30.0, "transient": 10.0,
            "velocities": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.75], "masks": ["", "L2", "R3"], "seeds": 8,
            "axes": [{"path": "rules.gain[2]", "values": [0.0, 0.25, 0.5, 0.75, 1.0, 1.25]}]}'
fi
echo "$SWEEP" > "$WORK/spec.json"

step() { echo; echo "== $1"; }
# run LIMIT_S CMD…: the command under timeout, then its exit status (124: timed out).
run() { local limit=$1; shift; timeout "$limit" "$@"; echo "[exit $?]" >&2; }
{
    date -u
    git log -1 --format='commit %H' 2>/dev/null
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null
    step "install check: are the [cuda] / [cuda13] extras satisfied by what is installed?"
    run 60 python3 sweeps/gpu/check_extras.py cuda cuda13
    step "walknet --version"
    run 60 "${W[@]}" --version
    step "walknet info"
    run 120 "${W[@]}" info
    run 120 "${W[@]}" info --json > "$WORK/info.json"
    step "walknet bench --body kinematic ${BENCH_KIN[*]}"
    run 240 "${W[@]}" bench --body kinematic --json "${BENCH_KIN[@]}" > "$WORK/bench_kinematic.json"
    cat "$WORK/bench_kinematic.json"
    step "walknet bench --body mjx ${BENCH_MJX[*]}"
    run 600 "${W[@]}" bench --body mjx --json --plot "$WORK/throughput_mjx.png" "${BENCH_MJX[@]}" \
        > "$WORK/bench_mjx.json"
    cat "$WORK/bench_mjx.json"
    step "walknet run --body mjx --velocity 0.3 --duration $RUN_S (default transient)"
    run 300 /usr/bin/time -f "wall %e s, max RSS %M KB" "${W[@]}" run --body mjx --velocity 0.3 \
        --duration "$RUN_S" --no-progress --out "$WORK/run_mjx"
    step "walknet sweep spec (kinematic, velocity x mask x rule-3 gain) and walknet plot"
    run 300 /usr/bin/time -f "wall %e s" "${W[@]}" sweep spec "$WORK/spec.json" --out "$WORK/sweep" \
        --no-progress
    for args in "--kind map --x velocity --y rules_gain_2 --color tcs" \
                "--kind amputation --x velocity" \
                "--kind delay31 --where amputated==\"\" --color rules_gain_2" \
                "--kind footfall --run 3"; do
        kind=$(echo "$args" | awk '{print $2}')
        # shellcheck disable=SC2086
        run 120 "${W[@]}" plot "$WORK/sweep" $args --out "$WORK/plot_$kind.png"
    done
    date -u
} > "$LOG" 2>&1
find "$WORK" -name '*.zarr' -prune -o -type f -print | sed "s|$WORK/||" > "$WORK/manifest.txt"
tar -C "$WORK" --exclude='*.zarr' -czf "$OUT/gpu_check.tar.gz" .
echo "done; $(wc -l < "$WORK/manifest.txt") files in gpu_check.tar.gz" >> "$LOG"
