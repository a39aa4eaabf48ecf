#!/usr/bin/env bash
# Runs metrics of studies/design_space.toml on the device machine's host cores (native
# MuJoCo through mujoco.batch), from the repo root with the wheels in .whl/ (README "GPU").
# The sweep resumes from the chunks already under results/design_space (carried with the
# working tree) and is stopped after $BUDGET_S seconds; what it stored comes back as
# $OUT/design_space.tgz (a tar: the device returns no deep folders), to be unpacked and
# its metric folders copied over results/design_space here. Every 30 s the chunks stored
# so far are counted into $OUT/progress.txt and the tar is refreshed, so a machine taken
# back still returns them.
#   [PROFILE=1|only] [CHUNK=256] BUDGET_S=280 bash sweep/tools/design_space_device.sh METRIC[,METRIC...]
set -u
metrics="${1:?usage: device.sh METRIC[,METRIC...]}"
python3 -m pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl \
  || { echo "wheel install failed"; exit 1; }
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
nproc | tee "$OUT/nproc.txt"

snapshot() {  # manifests first: every chunk a copied manifest lists is on disk by then
  local stage
  stage=$(mktemp -d)
  find results/design_space -name "*manifest.jsonl" -exec cp --parents {} "$stage" \;
  find results/design_space -name 'chunk-*.parquet' -exec cp --parents {} "$stage" \;
  { date +%T; grep -c '"kind": "chunk"' results/design_space/*/*/_manifest.jsonl; } \
    >> "$OUT/progress.txt" 2>/dev/null
  tar czf "$stage.tgz" -C "$stage" results && mv "$stage.tgz" "$OUT/design_space.tgz"
  rm -rf "$stage"
}

if [ -n "${PROFILE:-}" ]; then  # one chunk's build / physics / tick split, JAX on GPU then CPU
  first=${metrics%%,*}
  python -m sweep.tools.profile_chunk "$first" "${CHUNK:-256}" | tee -a "$OUT/profile.jsonl"
  JAX_PLATFORMS=cpu python -m sweep.tools.profile_chunk "$first" "${CHUNK:-256}" \
    | tee -a "$OUT/profile.jsonl"
  [ "$PROFILE" = only ] && exit 0  # measure chunk sizes without fixing one for the folders
fi

(trap exit TERM; while sleep "${SNAPSHOT_S:-30}" & wait $!; do snapshot; done) >/dev/null 2>&1 &
loop=$!
trap 'kill $loop 2>/dev/null' EXIT
# JAX on the CPU: the native backend's controller tick runs beside the host's physics
JAX_PLATFORMS=cpu timeout "${BUDGET_S:-280}" python -m sweep.cli envelope studies/design_space.toml \
  --backend mujoco --chunk-size "${CHUNK:-256}" --out results/design_space --only "$metrics" \
  > "$OUT/log.txt" 2>&1
rc=$?
kill "$loop"; wait "$loop" 2>/dev/null
snapshot
tail -n 20 "$OUT/log.txt"
echo "sweep exit $rc (124: stopped at BUDGET_S, resumable)"
exit "$rc"
