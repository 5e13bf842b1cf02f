#!/usr/bin/env bash
# Start or continue a claims sweep (config/sweeps/NAME.yaml: claims, the default, or its
# follow-on, followon) from its fixed commit, in a worktree and venv of its own
# (../NAME-code), into docs/results/NAME of this checkout, in the background. The same
# command continues it after any stop: finished runs are skipped, a run cut short
# continues from its last checkpoint (checkpoints are not committed, so a run cut short in
# a finished session starts again).
#   scripts/claims_sweep.sh [NAME]            # start or continue; log in runs/NAME_sweep.log
#   scripts/claims_sweep.sh [NAME] --status   # progress
# The commit is the one sweep.json names, else SWEEP_COMMIT, else HEAD.
set -euo pipefail
repo=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
name=claims
case ${1:-} in claims|followon) name=$1; shift ;; esac
out=$repo/docs/results/$name
tree=${CLAIMS_TREE:-$repo/../$name-code}
if [ "${1:-}" = --status ]; then
  exec "$tree/.venv/bin/qrl-nav" sweep --status "$out"
fi
commit=$(python3 -c "import json, sys; print(json.load(open(sys.argv[1]))['code'])" \
  "$out/sweep.json" 2>/dev/null || echo "${SWEEP_COMMIT:-$(git -C "$repo" rev-parse HEAD)}")
commit=$(git -C "$repo" rev-parse "${commit%%+*}^{commit}")
if [ ! -d "$tree" ]; then
  git -C "$repo" worktree add --detach "$tree" "$commit"
fi
test "$(git -C "$tree" rev-parse HEAD)" = "$commit" || {
  echo "$tree is at $(git -C "$tree" rev-parse HEAD), the sweep at $commit" >&2; exit 1; }
if [ ! -x "$tree/.venv/bin/qrl-nav" ]; then
  python3 -m venv "$tree/.venv"
  "$tree/.venv/bin/pip" install -q torch==2.13.0  # first: a local CPU wheel here
  "$tree/.venv/bin/pip" install -q -e "$tree[sweep]"
fi
mkdir -p "$out" "$repo/runs"
cd "$tree"
nohup .venv/bin/qrl-nav sweep "config/sweeps/$name.yaml" --out "$out" --cpus "${CPUS:-2}" \
  >>"$repo/runs/${name}_sweep.log" 2>&1 &
echo "$name sweep started (pid $!) from $commit into $out; log: $repo/runs/${name}_sweep.log"
