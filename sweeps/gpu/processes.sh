#!/usr/bin/env bash
# One sweep as N processes × 1 GPU (`walknet sweep spec --processes N`, docs/multiprocess.md)
# against 1 process × 1 GPU and 1 process × N GPUs, on a multi-GPU host (N = GPUs seen by
# nvidia-smi). Checks that the N-process store is byte-identical to the 1-process, 1-GPU store
# and records wall time and runs/s of each. Kinematic body, preset tuned, 4,096 runs × 30 s.
#
# Expected wall time on 2 H100s: about 5 minutes (3 sweeps of ~1 min: start-up and compile
# ~30 s per process, simulation ~1 s, host-side gait analysis ~10 s per process).
# --small: the same on this CPU (2 processes × 1 CPU device vs 1 × 1 and 1 × 2; 64 runs × 2 s),
# about 4 minutes on the loaded 2-core development machine (4.2 min measured, load ~12).
#
# Writes $OUT/processes_summary.json and $OUT/processes.tar.gz (logs, summaries; no stores).
set -uo pipefail
OUT=${OUT:?set OUT}
WORK=${WORK:-/tmp/processes}
SMALL=0
[[ "${1:-}" == "--small" ]] && SMALL=1
rm -rf "$WORK" && mkdir -p "$WORK" "$OUT"
cd "$(dirname "$0")/../.."

if [[ $SMALL == 1 ]]; then
  export JAX_PLATFORMS=cpu
  N=2 RUNS_SEEDS=8 VELS=8 DURATION=2 CHUNK=16
  ONE=(--cpu-devices 1) ALL=(--cpu-devices 2) EACH=(--cpu-devices 1)
  ONE_ENV=()
else
  N=$(nvidia-smi -L | wc -l)
  RUNS_SEEDS=32 VELS=128 DURATION=30 CHUNK=1024
  ONE=() ALL=() EACH=()
  ONE_ENV=(CUDA_VISIBLE_DEVICES=0)
fi
python - "$WORK/spec.json" "$VELS" "$RUNS_SEEDS" "$DURATION" <<'PY'
import json, sys
import numpy as np
path, vels, seeds, duration = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
spec = {"name": "processes", "preset": "tuned", "seeds": seeds, "duration": duration,
        "transient": min(10.0, duration / 2),
        "velocities": np.round(np.linspace(0.05, 0.7, vels), 4).tolist()}
open(path, "w").write(json.dumps(spec))
PY

run() {  # name, env…, -- , walknet args…
  local name=$1; shift
  local envs=()
  while [[ $1 != -- ]]; do envs+=("$1"); shift; done; shift
  local start=$EPOCHREALTIME rc
  timeout 900 env "${envs[@]}" python -m walknet_jax.cli "$@" > "$WORK/$name.log" 2>&1
  rc=$?
  echo "$name rc=$rc wall_s=$(python -c "print(round($EPOCHREALTIME - $start, 1))")" \
    | tee -a "$WORK/walls.txt"
}
SPEC=(sweep spec "$WORK/spec.json" --chunk "$CHUNK" --no-progress)
run one_process_one_device "${ONE_ENV[@]}" WALKNET_STAGE=processes -- "${ONE[@]}" "${SPEC[@]}" --out "$WORK/one"
run n_processes WALKNET_STAGE=processes -- "${EACH[@]}" "${SPEC[@]}" --out "$WORK/procs" --processes "$N"
run one_process_all_devices WALKNET_STAGE=processes -- "${ALL[@]}" "${SPEC[@]}" --out "$WORK/all"

timeout 300 python - "$WORK" "$N" > "$OUT/processes_summary.json" <<'PY'
import json, re, sys
from pathlib import Path
import numpy as np
import xarray as xr
work, n = Path(sys.argv[1]), int(sys.argv[2])
out = {"processes": n, "walls": (work / "walls.txt").read_text().splitlines()}
for name in ("one_process_one_device", "n_processes", "one_process_all_devices"):
    line = re.search(r"^\d+ runs, .*runs/s\).*$", (work / f"{name}.log").read_text(), re.M)
    out[name] = line.group(0) if line else "failed"
def files(d):
    return {str(f.relative_to(d)): f.read_bytes() for f in sorted(d.rglob("*"))
            if f.is_file() and f.name not in (".zattrs", ".zmetadata")}
a, b = work / "one" / "dataset.zarr", work / "procs" / "dataset.zarr"
if a.exists() and b.exists():
    fa, fb = files(a), files(b)
    out["n_processes_store_identical_to_one_process"] = fa.keys() == fb.keys() and all(
        fa[k] == fb[k] for k in fa)
    out["summary_csv_identical"] = (work / "one/summary.csv").read_bytes() == (
        work / "procs/summary.csv").read_bytes()
c = work / "all" / "dataset.zarr"
if a.exists() and c.exists():
    x, y = xr.open_zarr(a), xr.open_zarr(c)
    out["all_devices_swinging_equal"] = bool((x.swinging.values == y.swinging.values).all())
    out["all_devices_max_abs_x_diff_m"] = float(np.nanmax(np.abs(x.x.values - y.x.values)))
print(json.dumps(out, indent=2))
PY
cat "$OUT/processes_summary.json"
tar -czf "$OUT/processes.tar.gz" -C "$WORK" --exclude='*.zarr' --exclude=spec.json . 2>/dev/null
exit 0
