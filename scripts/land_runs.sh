#!/usr/bin/env bash
# Commit a sweep's finished runs (their small files, scores and curves) as they land, with
# the README's results block and the figures regenerated from them:
#   scripts/land_runs.sh docs/results/claims      (or docs/results/followon)
# The blocks and figures read every sweep below that has a directory.
# Only those files are staged and committed; nothing else.
set -euo pipefail
cd "$(dirname "$0")/.."
sweep=${1:?usage: scripts/land_runs.sh SWEEP_DIR}
sweeps=$(for dir in docs/results/table1 docs/results/claims docs/results/followon; do
  if [ -d "$dir" ]; then echo "$dir"; fi; done)  # in this order, as the results test reads them
files=$(.venv/bin/python scripts/sweep_results.py "$sweep" 2>/dev/null)
[ -n "$files" ] || { echo "no finished run in $sweep"; exit 0; }
echo "$files" | xargs git add --
if git diff --cached --quiet -- "$sweep"; then
  echo "nothing new in $sweep"; exit 0
fi
.venv/bin/python scripts/results_readme.py $sweeps --committed \
  --write README.md docs/results.md 2>/dev/null
.venv/bin/qrl-nav plot $sweeps --paper --out docs/results/figures >/dev/null 2>&1
git add README.md docs/results.md docs/results/figures
done=$(ls "$sweep"/*/eval.json 2>/dev/null | wc -l)
git commit -q -m "$(basename "$sweep") sweep: $done runs done" -- "$sweep" README.md \
  docs/results.md docs/results/figures
git log -1 --oneline
