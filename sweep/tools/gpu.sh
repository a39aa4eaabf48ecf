#!/usr/bin/env bash
# The GPU half of issue 8, run on the device machine from the repo root (wheels in .whl/,
# see README "GPU"). Each step appends JSON lines to $OUT/bench.jsonl as it finishes, so a
# machine taken back mid-call still returns what was measured.
#   bash sweep/tools/gpu.sh "STEP;STEP;..."   where STEP is a `sweep bench` argument list
set -u
pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl 2>&1 | grep -v WARNING
export PYTHONPATH=/tmp/site:$PWD
export XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_triton_gemm_any=true"  # as the MJX docs advise
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/gpu.txt"
IFS=';' read -ra STEPS <<< "$1"
for step in "${STEPS[@]}"; do
  echo "== sweep bench $step" | tee -a "$OUT/log.txt"
  # shellcheck disable=SC2086
  timeout "${STEP_TIMEOUT:-240}" python -m sweep.tools.bench $step --json "$OUT/bench.jsonl" \
    >> "$OUT/log.txt" 2>&1 || echo "   (exit $?)" | tee -a "$OUT/log.txt"
  tail -n 4 "$OUT/log.txt"
done
