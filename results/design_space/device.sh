#!/usr/bin/env bash
# Runs metrics of studies/design_space.toml on the device machine's host cores (native
# MuJoCo through mujoco.batch), from the repo root with the wheels in .whl/ (README "GPU").
# The sweep resumes from the chunks already under results/design_space (carried with the
# working tree) and is stopped after $BUDGET_S seconds; what it stored comes back under
# $OUT/design_space.tgz (a tar: the device returns no deep folders), to be unpacked over
# results/design_space here. Every 30 s the chunks stored so far are counted into
# $OUT/progress.txt, and the tar is refreshed, so a machine taken back still returns them.
#   [PROFILE=1] BUDGET_S=280 bash results/design_space/device.sh METRIC[,METRIC...]
set -u
pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl 2>&1 | grep -v WARNING
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
nproc | tee "$OUT/nproc.txt"
snapshot() {
  { date +%T; grep -c '"kind": "chunk"' results/design_space/*/*/manifest.jsonl 2>/dev/null; } \
    >> "$OUT/progress.txt"
  tar czf "$OUT/.ds.tgz" results/design_space && mv "$OUT/.ds.tgz" "$OUT/design_space.tgz"
}
if [ -n "${PROFILE:-}" ]; then  # where a chunk's time goes, JAX tick on the GPU and on the CPU
  python results/design_space/profile_chunk.py max_trench_width 256 2>&1 | tail -n 1 | tee -a "$OUT/profile.jsonl"
  JAX_PLATFORMS=cpu python results/design_space/profile_chunk.py max_trench_width 256 2>&1 | tail -n 1 \
    | tee -a "$OUT/profile.jsonl"
fi
(while sleep 30; do snapshot; done) &
# JAX on the CPU: the native backend's controller tick runs beside the host's physics
JAX_PLATFORMS=cpu timeout "${BUDGET_S:-280}" python -m sweep.cli envelope studies/design_space.toml \
  --backend mujoco --chunk-size "${CHUNK:-256}" --out results/design_space --only "$1" \
  2>&1 | tee "$OUT/log.txt" | tail -n 20
echo "exit ${PIPESTATUS[0]}"
kill %1
snapshot
