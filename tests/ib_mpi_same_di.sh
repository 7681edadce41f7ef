#!/usr/bin/env bash
# The IB reference on 2 MPI ranks gives the DI curve of 1 rank (to round-off:
# the distributed LU orders its sums differently), and a 2-rank checkpoint
# resumes on 1 rank onto the same curve.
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
# A 2-rank run stopped by SIGTERM after its first checkpoint, resumed on 1
# rank (the unknowns found by support point), ends on the DI curve of an
# uninterrupted 1-rank run: the same bound as above.
cut=(run "$src/cases/stenosis_45um.toml" --method ib --no-plots --quiet
     --set "time.end=0.06 ms" --set "time.sample_interval=0.002 ms" --set "output.shape_times=[0]"
     --set "output.profile_time=0.06 ms" --set output.fields=false --set ib.refinement=1 --set "ib.time_step=1e-3 ms"
     --set "membrane.x0=20 um" --set "output.checkpoint_interval=0.01 ms")
"$rbcflow" "${cut[@]}" --out "$work/cut_ref"
mpirun -np 2 "$rbcflow" "${cut[@]}" --out "$work/cut" &
pid=$!
for _ in $(seq 600); do [ -f "$work/cut/checkpoint.h5" ] && break; sleep 0.05; done
kill -TERM "$pid"
wait "$pid" || true   # mpirun reports the ranks' exit 143
grep -q '"status": "interrupted"' "$work/cut/summary.json"
"$rbcflow" run --resume "$work/cut" --quiet
python3 - "$work" <<'PY'
import csv, json, sys
w = sys.argv[1]
def col(d, name):
    return [float(r[name]) for r in csv.DictReader(open(f"{w}/{d}/timeseries.csv"))]
a, b = col("cut_ref", "di"), col("cut", "di")
s = json.load(open(f"{w}/cut/summary.json"))
assert s["status"] == "completed" and s["resumed"] and s["mpi_ranks"] == 1, s
assert len(a) == len(b) and len(a) > 20, (len(a), len(b))
diff = max(abs(x - y) for x, y in zip(a, b))
print(f"2 ranks stopped, resumed on 1: {len(b)} samples, DI {b[-1]:.6f} (uninterrupted 1 rank {a[-1]:.6f}); max |difference| {diff:.3g}")
assert diff < 1e-6, diff
PY
