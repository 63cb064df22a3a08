#!/usr/bin/env bash
# Wall time of the Panda campaign on a local Dask cluster (a scheduler and one worker
# process with 2 single-threaded workers, all on 127.0.0.1), against the local process pool.
#
#   bash scripts/campaign_dask_timing.sh
set -euo pipefail
out=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$out"' EXIT
dask scheduler --host 127.0.0.1 --port 8786 --no-dashboard > "$out/scheduler.log" 2>&1 &
sleep 3
dask worker tcp://127.0.0.1:8786 --nworkers 2 --nthreads 1 --no-dashboard > "$out/worker.log" 2>&1 &
sleep 5
echo "== local process pool (2 workers)"
ftc-pin campaign examples/campaign_panda.toml --out "$out/local" --workers 2 > "$out/local.txt"; head -1 "$out/local.txt"
echo "== Dask cluster at tcp://127.0.0.1:8786 (2 workers)"
ftc-pin campaign examples/campaign_panda.toml --out "$out/dask" --scheduler tcp://127.0.0.1:8786 > "$out/dask.txt"; head -1 "$out/dask.txt"
python - "$out" <<'PY'
import sys, pandas as pd
a = pd.read_csv(f"{sys.argv[1]}/local/results.csv").drop(columns=["wall_time"])
b = pd.read_csv(f"{sys.argv[1]}/dask/results.csv").drop(columns=["wall_time"])
pd.testing.assert_frame_equal(a, b)
print(f"identical tables: {len(a)} rows")
PY
