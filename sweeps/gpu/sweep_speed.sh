#!/usr/bin/env bash
# Sweep engine at device speed on one GPU: the 1,008,000-run kinematic sweep (velocity × each
# rule gain × start postures, tuned, 30 s) end to end beside the closed loop at the same chunk,
# its continuum map, and the 10,296-run MJX sweep (30 s) beside the MJX closed loop at its
# batch — each pair measured in one process (sweeps/benchmark_sweep.py).
#
# Expected wall time on an H100: about 6 minutes (imports ~15 s per process; 1 M sweep ~1-2
# min + its bench ~15 s + one chunk re-timed ~10 s; map ~30 s; MJX bench ~45 s + MJX sweep
# ~1.5 min). Every stage has its own time limit; the archive is written whatever happens.
#
# Usage:  OUT=/some/dir bash sweeps/gpu/sweep_speed.sh [--small]
# --small runs the same code on tiny sweeps: a CPU check (its MJX compiles take minutes on a
# shared 2-core CPU: 8-15 min in all there).
# Writes $OUT/sweep_speed.log (all numbers) and $OUT/sweep_speed.tar.gz (JSON of each
# measurement, the continuum map PNG + medians CSV, the MJX sweep's summary.csv.gz).
set -uo pipefail
: "${OUT:?set OUT to an output directory}"
export PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORK=${WORK:-/tmp/sweep_speed}
rm -rf "$WORK" && mkdir -p "$WORK/results"
LOG="$OUT/sweep_speed.log"
SMALL=()
CHUNKS=(63000 21000)  # 16 chunks of 63,000 = 1,008,000 runs (48 of 21,000 if that fails)
LIMIT=240             # s per benchmark process (the 1 M target is 120 s)
if [[ "${1:-}" == "--small" ]]; then
    SMALL=(--small)
    CHUNKS=(72 24)
    LIMIT=1200        # MJX compiles take minutes on a shared 2-core CPU
fi

{
    date -u
    python3 -c "import jax, mujoco; print('jax', jax.__version__, 'mujoco', mujoco.__version__, jax.devices())"
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null
    git -C "$PWD" log -1 --format='commit %H %s' 2>/dev/null
    for chunk in "${CHUNKS[@]}"; do
        echo "== 1 M kinematic sweep (rule gain x velocity x postures) vs bench, chunk $chunk"
        timeout "$LIMIT" python3 sweeps/benchmark_sweep.py --sweep million --chunk "$chunk" \
            --out "$WORK/million" --json "$WORK/results/million.json" --no-progress "${SMALL[@]}"
        rc=$?
        [[ $rc == 0 || $rc == 124 ]] && break  # retry a smaller chunk only after a quick failure
        echo "(failed with chunk $chunk, rc $rc)"
    done
    echo "== continuum map of the 1 M sweep"
    timeout 90 python3 sweeps/rule_gain_continuum.py --out "$WORK/million" --plot-only
    cp "$WORK/million/rule_gain_continuum.png" "$WORK/million/rule_gain_maps.csv" \
        "$WORK/million/spec.json" "$WORK/results/" 2>/dev/null
    echo "== 10,296-run MJX sweep vs the MJX closed loop at its batch (bench 2 s, scaled)"
    timeout "$LIMIT" python3 sweeps/benchmark_sweep.py --sweep mjx10k --bench-duration 2 \
        --out "$WORK/mjx10k" --json "$WORK/results/mjx10k.json" --no-progress "${SMALL[@]}"
    [[ -f "$WORK/mjx10k/summary.csv" ]] \
        && gzip -c "$WORK/mjx10k/summary.csv" > "$WORK/results/mjx10k_summary.csv.gz"
    date -u
} > "$LOG" 2>&1
tar -C "$WORK/results" -czf "$OUT/sweep_speed.tar.gz" .
echo "done; $(ls "$WORK/results" | wc -l) files in sweep_speed.tar.gz" >> "$LOG"
