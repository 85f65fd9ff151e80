#!/usr/bin/env bash
# One GPU session on the lent device machine (see README "GPU"): install the carried wheels, then run the part named
# by $1 (tests [limit] [path under the repo], bench [limit] or extra [limits]) with its output under $OUT. Each step has its own time limit so a call returns its files.
set -u
R=$PWD
ls /tmp/site >/dev/null 2>&1 || (cd /tmp/gw && for f in *.part00; do cat "${f%.part00}".part* > "${f%.part00}"; done \
  && python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site /tmp/gw/*.whl)
export PYTHONPATH=/tmp/site
python3 -m pip install -q --no-index --no-deps --no-build-isolation --target /tmp/site --upgrade "$R" > /dev/null 2>&1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/gpu.txt" 2>&1
cd /tmp
case "$1" in
  tests)
    timeout 120 python3 -m terrasim doctor > "$OUT/doctor.txt" 2>&1
    TERRASIM_TEST_BACKENDS=numpy,warp-cpu,warp-cuda,taichi-cuda timeout "${2:-380}" python3 -m pytest -q -n 12 \
      -p no:cacheprovider --rootdir="$R" -c "$R/pyproject.toml" "$R/${3:-tests}" > "$OUT/tests.txt" 2>&1
    tail -5 "$OUT/tests.txt"; cat "$OUT/doctor.txt" | tail -12 ;;
  bench)
    export PYTHONPATH=/tmp/site:$R
    for backend in warp taichi; do
      timeout "${2:-200}" python3 -m benchmarks roofline grid sweep --devices cuda:0 --backends $backend \
        --out "$OUT/$backend" > "$OUT/bench_$backend.txt" 2>&1
      tail -40 "$OUT/bench_$backend.txt"
    done ;;
  extra)
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-150}" python3 -m benchmarks scm-rig --devices cuda:0 --backends warp --out "$OUT/scm" \
      > "$OUT/bench_scm.txt" 2>&1; tail -20 "$OUT/bench_scm.txt"
    timeout "${3:-120}" python3 -m benchmarks sweep-scaling --devices cuda:0 --out "$OUT/scaling" \
      > "$OUT/bench_scaling.txt" 2>&1; tail -12 "$OUT/bench_scaling.txt" ;;
esac
