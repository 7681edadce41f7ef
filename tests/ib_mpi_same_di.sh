#!/usr/bin/env bash
# The IB reference on 2 MPI ranks gives the DI curve of 1 rank (to round-off:
# the distributed LU orders its sums differently); its checkpoint needs 2 ranks.
# usage: ib_mpi_same_di.sh RBCFLOW SOURCE_DIR WORKDIR
set -euo pipefail
rbcflow="$1"; src="$2"; work="$3"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
rm -rf "$work"; mkdir -p "$work"
args=(run "$src/cases/stenosis_45um.toml" --method ib --no-plots --quiet
      --set "time.end=0.03 ms" --set "time.sample_interval=0.002 ms" --set "output.shape_times=[0]"
      --set "output.profile_time=0.03 ms" --set output.fields=false --set ib.refinement=1 --set "ib.time_step=2e-3 ms"
      --set "membrane.x0=20 um")
"$rbcflow" "${args[@]}" --out "$work/np1"
mpirun -np 2 "$rbcflow" "${args[@]}" --out "$work/np2"
python3 - "$work" <<'PY'
import csv, json, sys
w = sys.argv[1]
def col(d, name):
    return [float(r[name]) for r in csv.DictReader(open(f"{w}/{d}/timeseries.csv"))]
a, b = col("np1", "di"), col("np2", "di")
assert len(a) == len(b) and len(a) > 10, (len(a), len(b))
diff = max(abs(x - y) for x, y in zip(a, b))
ranks = json.load(open(f"{w}/np2/summary.json"))["mpi_ranks"]
print(f"DI over {len(a)} samples: 1 rank {a[0]:.6f} -> {a[-1]:.6f}, 2 ranks -> {b[-1]:.6f}; max |difference| {diff:.3g}; ranks {ranks}")
assert ranks == 2
assert a[-1] - a[0] > 1e-3, "the cell must deform for the check to mean something"
assert diff < 1e-6, diff
PY
# A 2-rank checkpoint is refused by 1 rank (its solution is numbered by the
# 2-rank partition), with a message that says how to resume it.
set +e
msg=$("$rbcflow" run --resume "$work/np2" --quiet 2>&1); rc=$?
set -e
echo "resume of the 2-rank run on 1 rank: exit $rc: $msg"
[ "$rc" -eq 1 ] && grep -q "same number of ranks" <<<"$msg"
