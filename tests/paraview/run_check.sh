#!/usr/bin/env bash
# CTest's ParaView check (issue #19): a short run of the reduced comparison
# case by SPH (and by IB when built), then tests/paraview/check_outputs.py
# under pvbatch in a virtual X display.
#   run_check.sh RBCFLOW SOURCE_DIR WORK_DIR WITH_IB(0|1)
# Without ParaView it is skipped (exit 77), unless RBC_REQUIRE_PARAVIEW=1
# (CI sets it), when that is a failure.
set -euo pipefail
rbcflow="$1" src="$2" work="$3" with_ib="$4"
if ! command -v pvbatch >/dev/null 2>&1 || ! command -v xvfb-run >/dev/null 2>&1; then
  if [ "${RBC_REQUIRE_PARAVIEW:-0}" = 1 ]; then
    echo "run_check: pvbatch or xvfb-run not found, and RBC_REQUIRE_PARAVIEW=1" >&2
    exit 1
  fi
  echo "skipped: ParaView is not installed (tools/quickstart.sh paraview installs it)"
  exit 77
fi
if [ "$(id -u)" -eq 0 ]; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fi
rm -rf "$work"
mkdir -p "$work"
short=(--no-plots --quiet --set output.fields=true --set "time.end=0.02 ms" --set "time.field_interval=0.01 ms"
       --set "output.shape_times=[0, \"0.02 ms\"]" --set "output.profile_time=0.02 ms")
runs=("$work/sph")
"$rbcflow" run "$src/cases/compare_ci.toml" --method sph --out "$work/sph" "${short[@]}"
if [ "$with_ib" = 1 ]; then
  "$rbcflow" run "$src/cases/compare_ci.toml" --method ib --out "$work/ib" "${short[@]}"
  runs+=("$work/ib")
fi
# The virtual X server is infrastructure, not what is tested: when pvbatch
# cannot connect to it (seen once under a loaded CI machine: "bad X server
# connection"), the check is run again, at most three times in all.
log="$work/pvbatch.log"
for attempt in 1 2 3; do
  status=0
  xvfb-run -a -s "-screen 0 1280x1024x24" pvbatch "$src/tests/paraview/check_outputs.py" \
    --render "$src/tools/paraview/render_run.py" "${runs[@]}" > "$log" 2>&1 || status=$?
  cat "$log"
  if [ "$status" -eq 0 ] || ! grep -q "bad X server connection" "$log"; then
    exit "$status"
  fi
  echo "run_check: attempt $attempt could not connect to the virtual X server; again"
  sleep 2
done
exit "$status"
