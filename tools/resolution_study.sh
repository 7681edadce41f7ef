#!/usr/bin/env bash
# Resolution study of a cell case with SPH: one run per spacing, then a table
# and a plot of DI(t) against the finest run.
#   tools/resolution_study.sh CASE OUTDIR SPACING_UM...   e.g. cases/stenosis_45um.toml runs/res 0.4 0.3 0.2
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rbcflow="${RBCFLOW:-$here/build/apps/rbcflow/rbcflow}"
case_file="$1"; out="$2"; shift 2
mkdir -p "$out"
for dx in "$@"; do
  "$rbcflow" run "$case_file" --method sph --out "$out/dx_${dx}um" --set "sph.spacing=${dx} um" \
    --set output.fields=false --no-plots --quiet
done
"${RBC_PYTHON:-/usr/bin/python3}" "$here/tools/plot_resolution.py" "$out" "$@"
