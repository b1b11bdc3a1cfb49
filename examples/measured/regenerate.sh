#!/usr/bin/env bash
# Regenerates the example measured data set of docs/diagnose.md: seven launches (one flat,
# four heavy-vehicle on 10 %, two hill starts on 12 %) with a hidden effect of seeded magnitude.
# The effect is written to launches_truth.json, never into the data file.
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
if command -v clutch >/dev/null 2>&1; then run=(clutch); else
  py="$root/.venv/bin/python"; [ -x "$py" ] || py=python3
  run=(env PYTHONPATH="$root" "$py" -m clutch_cli.main)
fi
rm -f "$here/launches.csv" "$here/launches_truth.json"
"${run[@]}" generate-measured "$here/launches.csv" --effect friction_fade --seed 7 --truth "$here/launches_truth.json"
