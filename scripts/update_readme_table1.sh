#!/usr/bin/env bash
# Refresh the README's Table 1 block (between the table1 markers) and the paper's figures
# from the committed sweep runs: scripts/update_readme_table1.sh [SWEEP_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
sweep=${1:-docs/results/table1}
block=$(python scripts/table1_readme.py "$sweep" 2>/dev/null)
python - "$block" <<'PY'
import re, sys
from pathlib import Path
readme = Path('README.md')
text = readme.read_text()
new = f'<!-- table1 -->\n{sys.argv[1]}\n<!-- /table1 -->'
readme.write_text(re.sub(r'<!-- table1 -->.*?<!-- /table1 -->', lambda _: new, text, flags=re.S))
PY
qrl-nav plot "$sweep" --paper --out "$sweep/figures" 2>/dev/null
