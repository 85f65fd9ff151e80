#!/usr/bin/env bash
# One GPU session on the lent device machine (see README "GPU"): install the carried wheels, then run the part named
# by $1 (tests [limit] [paths under the repo], bench [limit], roofline [limit] [backends] [tag] [schedule], baseline
# DIR [limit] [backends], aba DIR [limit] [backends],
# no-fast-math [limit], walks, fused-split [limits], profile [limit], rigs LIMIT BACKEND JOBS, kernel-times TREE
# [SETTINGS...], source [limit] [kernels], variants LIMIT SCHEDULES..., recorded-launches [limit], contact-share
# [limit] [backends] or extra [limits]) with its output under $OUT. Each step has its own time limit so a call
# returns its files. A variant is a schedule, ``field=value,...`` (``python -m benchmarks --help`` lists the fields).
# The wheels (the machine has no package registry): the workspace tool `gpu-wheels taichi==1.7.4 warp-lang==1.20.1 dill
# colorama rich markdown-it-py mdurl pygments trimesh opencv-python-headless pydantic pydantic-core annotated-types
# typing-inspection typing-extensions pytest-timeout` here, then one call a folder, back to back, each carrying its
# .gpu-wheels-N with `mkdir -p /tmp/gw && cp .gpu-wheels-N/* /tmp/gw/`. (In December 2026 the machine had its own
# scipy, pandas, pyarrow, matplotlib, hypothesis and an OpenCV, but no pydantic; `tests` writes where each module came
# from.) Short of device time, Warp alone takes three transfers: regroup the folders (OpenCV and Taichi split across
# 1 and 4; a wheel missing a part breaks the whole install) as .gpu-lean-1 (the small wheels of 1 and 2, none of
# OpenCV, and Warp's part02), .gpu-lean-2 and -3 (Warp's part00 and part01), then run `NO_DOCTOR=1
# TEST_BACKENDS=numpy,warp-cuda ... tests` (where test_doctor fails, rightly: Taichi is a required dependency) or
# `roofline LIMIT warp`. Taichi alone (no Warp, no OpenCV) fits one carry: .gpu-taichi (ignored), Taichi's wheel
# unzipped and repacked as taichi.tar.xz (36 MB; the wheel itself is 56 MB) beside the small wheels of 1 and 2, 40 MB
# in all, installed below when the tree holds it; then TEST_BACKENDS=numpy,taichi-cuda NO_DOCTOR=1 ... tests.
set -u
R=$PWD
if [ -f "$R/.gpu-taichi/taichi.tar.xz" ] && ! ls /tmp/site >/dev/null 2>&1; then
  mkdir -p /tmp/site && xz -dc "$R/.gpu-taichi/taichi.tar.xz" | tar -x -C /tmp/site \
    && python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site "$R"/.gpu-taichi/*.whl
fi
ls /tmp/site >/dev/null 2>&1 || (cd /tmp/gw && for f in *.part00; do cat "${f%.part00}".part* > "${f%.part00}"; done \
  && python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site /tmp/gw/*.whl)
export PYTHONPATH=/tmp/site
python3 -m pip install -q --no-index --no-deps --no-build-isolation --target /tmp/site --upgrade "$R" > /dev/null 2>&1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/gpu.txt" 2>&1
cd /tmp
case "$1" in
  tests)
    # TEST_BACKENDS: another backend list (a call short of device time, without the Taichi wheels); NO_DOCTOR=1
    # skips the doctor
    [ "${NO_DOCTOR:-0}" = 1 ] || timeout 120 python3 -m terrasim doctor > "$OUT/doctor.txt" 2>&1
    paths=("$R/tests"); [ $# -ge 3 ] && paths=("${@:3}") && paths=("${paths[@]/#/$R/}")
    # where each third-party module comes from (the machine's own environment or the carried wheels in /tmp/site)
    python3 -c "import importlib
for m in ('cv2', 'pydantic', 'scipy', 'pandas', 'pyarrow', 'matplotlib', 'trimesh', 'hypothesis', 'ray',
          'pytest_timeout', 'xdist', 'warp', 'taichi'):
    try: module = importlib.import_module(m); print(m, getattr(module, '__version__', '?'), module.__file__)
    except Exception as error: print(m, 'missing:', error)" > "$OUT/modules.txt" 2>&1
    export TERRASIM_TEST_BACKENDS=${TEST_BACKENDS:-numpy,warp-cpu,warp-cuda,taichi-cuda}
    options=(-p no:cacheprovider --rootdir="$R" -c "$R/pyproject.toml")
    python3 -m pytest -q --collect-only "${options[@]}" "${paths[@]}" 2>/dev/null | grep "::" > "$OUT/collected.txt"
    # -v names each test as it ends, so a run cut off by its limit still says which tests never ended
    # a test that hangs fails after $TEST_TIMEOUT s with its stack (pytest-timeout), and the rest go on
    timeout -k 10 "${2:-380}" python3 -m pytest -v -n 12 --durations=25 -o timeout="${TEST_TIMEOUT:-120}" \
      "${options[@]}" "${paths[@]}" \
      > "$OUT/tests.txt" 2>&1
    pkill -f "[p]ytest" 2>/dev/null  # the workers of a run cut off outlive it, and would load the GPU for later steps
    # a worker's "[gwN] [ P%] OUTCOME path::id" lines; ids may hold spaces; a Taichi log line may trail on the line
    grep -E "^\[gw[0-9]+\] \[ *[0-9]+%\] (PASSED|FAILED|SKIPPED|XFAIL|XPASS|ERROR) " "$OUT/tests.txt" \
      | sed -E 's#^[^]]*\] \[[^]]*\] [A-Z]+ [^ ]*(tests/)#\1#; s# \[[WIE] [0-9/]+ .*$##; s# +$##' | sort \
      > "$OUT/ended.txt"
    sed "s#.*\(tests/\)#\1#" "$OUT/collected.txt" | sort | comm -23 - "$OUT/ended.txt" > "$OUT/unended.txt"
    tail -5 "$OUT/tests.txt"
    echo "collected $(wc -l < "$OUT/collected.txt"), never ended $(wc -l < "$OUT/unended.txt"):"
    head -40 "$OUT/unended.txt"; cat "$OUT/modules.txt"; tail -12 "$OUT/doctor.txt" 2>/dev/null ;;
  bench)
    # the tables (CSV with the device name kept; the JSON is the same rows)
    export PYTHONPATH=/tmp/site:$R
    for backend in warp taichi; do
      timeout "${2:-200}" python3 -m benchmarks roofline grid sweep --devices cuda:0 --backends $backend \
        --out "$OUT/$backend" > "$OUT/bench_$backend.txt" 2>&1
      rm -f "$OUT/$backend/results.json"; tail -40 "$OUT/bench_$backend.txt"
    done ;;
  roofline)
    # this tree's roofline alone, one summary line per row in roofline[_TAG].txt (to set beside baselines in one
    # call); $3: the backends (default "warp taichi"), $4: a tag for the file, $5: its schedule (a variant)
    export PYTHONPATH=/tmp/site:$R
    tag=${4:+_$4}
    for backend in ${3:-warp taichi}; do
      timeout "${2:-100}" python3 -m benchmarks roofline --devices cuda:0 --backends $backend --out "$OUT/r/$backend" \
        ${5:+--schedule "$5"} > /dev/null 2>&1
    done
    (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$OUT"/r/*) > "$OUT/roofline$tag.txt" 2>&1
    rm -rf "$OUT/r"; grep -v "one wheel |\|device copy" "$OUT/roofline$tag.txt" ;;
  baseline)
    # $2: a source tree of an older commit (git archive COMMIT | tar -x -C DIR), its roofline beside this one's in
    # one call, one summary line per row in baseline_DIR.txt: each tree's own benchmarks drive its own package (the
    # older tree's from its folder, its package installed in /tmp/site_DIR), backend by backend, the older first;
    # the roofline's rows keep their names across trees; $3: each run's limit, $4: the backends ("warp taichi")
    name=$(basename "$2"); B=/tmp/site_$name; T=$(cd "$R/$2" && pwd)
    ls $B >/dev/null 2>&1 || python3 -m pip install -q --no-index --no-deps --no-build-isolation --target $B \
      "$T" > /dev/null 2>&1
    for backend in ${4:-warp taichi}; do
      (cd "$T" && PYTHONPATH=$B:/tmp/site:$T timeout "${3:-150}" python3 -m benchmarks roofline --devices cuda:0 \
        --backends $backend --out "$OUT/b/${name}_$backend" > /dev/null 2>&1)
      (cd "$R" && PYTHONPATH=/tmp/site:$R timeout "${3:-150}" python3 -m benchmarks roofline --devices cuda:0 \
        --backends $backend --out "$OUT/b/this_$backend" > /dev/null 2>&1)
    done
    (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$OUT"/b/${name}_* "$OUT"/b/this_*) \
      > "$OUT/baseline_$name.txt" 2>&1
    rm -rf "$OUT/b"; grep -v "one wheel |\|device copy" "$OUT/baseline_$name.txt" ;;
  aba)
    # $2 an older tree as for baseline: this tree's roofline, then the older's, then this one's again (A-B-A, so a
    # call's order cannot pass for a change), in roofline_first.txt and baseline_DIR.txt; $3 each run's limit,
    # $4 the backends
    (cd "$R" && bash benchmarks/gpu_session.sh roofline "${3:-150}" "${4:-warp taichi}" first > /dev/null)
    (cd "$R" && bash benchmarks/gpu_session.sh baseline "$2" "${3:-150}" "${4:-warp taichi}" > /dev/null)
    cat "$OUT/roofline_first.txt" "$OUT/baseline_$(basename "$2").txt" | grep -v "one wheel |\|device copy" ;;
  traverse)
    # the batched traverse (issue 37): python -m benchmarks traverse on this machine's CPU and its GPU ($2: its
    # limit), then sweep-trafficability end to end on the GPU ($3: its limit), its mobility map and T_D distribution
    # back; then the particle soil's benchmark (issue 39, $4: its limit)
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-300}" python3 -m benchmarks traverse --devices cpu,cuda:0 --backends warp --out "$OUT/traverse" \
      > "$OUT/traverse.txt" 2>&1; rm -f "$OUT/traverse/results.json"; tail -60 "$OUT/traverse.txt"
    (time timeout "${3:-240}" python3 -m terrasim sweep sweep-trafficability --out /tmp/traffic --device cuda:0 \
      --progress-every 20) > "$OUT/traffic.txt" 2>&1
    python3 -m terrasim sweep --plot /tmp/traffic >> "$OUT/traffic.txt" 2>&1
    cp /tmp/traffic/mobility.png /tmp/traffic/effort_distribution.png "$OUT/" 2>/dev/null; tail -12 "$OUT/traffic.txt"
    timeout "${4:-150}" python3 -m benchmarks.particles --devices cuda:0 --cells 0.005,0.0025 --per-cell 8,4 \
      > "$OUT/particles.txt" 2>&1; tail -20 "$OUT/particles.txt" ;;
  no-fast-math)
    # the Warp roofline without CUDA's fast intrinsics, to show what they bring (same machine, same call)
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-150}" python3 -m benchmarks roofline --devices cuda:0 --backends warp --schedule fast_math=false \
      --out "$OUT/no_fast_math" > "$OUT/no_fast_math.txt" 2>&1; tail -14 "$OUT/no_fast_math.txt" ;;
  walks)
    # the walks of a window beside the defaults, in one call: Warp's walks for the stress and fused kernels
    # (walk_contact / walk_fused: rows, columns or band), register caps (max_registers_*, none = the compiler's
    # choice), Taichi's lanes per row (lanes_*), then 64 multisection candidates (section_*) for the single solve;
    # one summary line per row in walks.txt, written as each variant ends
    export PYTHONPATH=/tmp/site:$R
    summary() { (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$1") >> "$OUT/walks.txt" 2>&1; rm -rf "$1"; }
    variant() {  # $1: a folder name, $2: the backends, $3: the schedule
      timeout 100 python3 -m benchmarks roofline --devices cuda:0 --backends "$2" --schedule "$3" --out "$OUT/$1" \
        > /dev/null 2>&1; summary "$OUT/$1"
    }
    for pair in "columns band" "columns rows" "band band" "rows rows"; do
      set -- $pair; variant "walk_$1_$2" warp "walk_contact=$1,walk_fused=$2"
    done
    # register caps (contact, fused, soil update; the defaults are 128, 128 and 72): the compiler's own, the soil
    # update at 64 (8 blocks an SM instead of 7), the two reductions at 96 (5 blocks, spills)
    for triple in "none none none" "128 128 64" "96 96 none"; do
      set -- $triple
      variant "registers_$1_$2_$3" warp "max_registers_contact=$1,max_registers_fused=$2,max_registers_rut=$3"
    done
    for pair in "1 8" "1 1" "8 8" "1 32"; do
      set -- $pair; variant "lanes_$1_$2" taichi "lanes_contact=$1,lanes_fused=$2"
    done
    variant section64 warp,taichi "section_candidates=64,section_cells=262144"
    grep -v "one wheel |\|device copy" "$OUT/walks.txt" ;;
  profile)
    # Nsight Compute on the cell kernels' second launches: speed of light, occupancy, launch, compute, warp-stall and
    # instruction sections, Warp first, then Taichi (its tasks are named after the Python kernels, the parallel ones
    # "range_for"; its stress and fused kernels each run a second, the fold: 5 launches a round, 3 in Warp)
    export PYTHONPATH=/tmp/site:$R
    for backend in warp taichi; do
      # (Warp: the stress evaluation, the soil update, then the fused pass, split by default at 4096 worlds)
      launches=4; names="contact|rut|fused|boxed"
      [ $backend = taichi ] && launches=5 && names="(contact|rut|fused).*range_for"
      timeout "${2:-150}" /usr/local/cuda/bin/ncu --section SpeedOfLight --section Occupancy --section LaunchStats \
        --section ComputeWorkloadAnalysis --section WarpStateStats --section MemoryWorkloadAnalysis \
        --section InstructionStats \
        -k regex:"$names" --launch-skip $launches --launch-count $launches \
        python3 -m benchmarks.kernel_probe $backend cuda:0 4096 > "$OUT/ncu_$backend.txt" 2>&1
      grep -E "^  [a-z_]|Duration|Throughput|Registers|Achieved Occ|Theoretical Occ|Warp Cycles|Issued Ipc|Block Size|Grid Size|Executed Ipc|Stall|Local|Executed Instructions  " "$OUT/ncu_$backend.txt" | cut -c1-140 | head -90
    done ;;
  kernel-times)
    # Nsight Compute's duration (locked clocks) and instructions of each Warp cell kernel (``benchmarks.kernel_times``),
    # for the tree in $2 ("." this one, else a folder of an older commit: git archive COMMIT | tar -x -C DIR), each
    # tree's own ``kernel_probe`` driving its own package, under each of $3... ("" = the defaults): this tree takes a
    # schedule (field=value,...), an older tree of TERRASIM_* environment settings those; steadier than wall times
    name=$(basename "$2"); B=/tmp/site; T=$R
    if [ "$2" != "." ]; then
      B=/tmp/site_$name; T=$(cd "$R/$2" && pwd)
      ls $B >/dev/null 2>&1 || python3 -m pip install -q --no-index --no-deps --no-build-isolation --target $B \
        "$T" > /dev/null 2>&1
    fi
    metrics=gpu__time_duration.sum,smsp__inst_executed.sum,sm__warps_active.avg.pct_of_peak_sustained_active
    tree=$2; shift 2; [ $# -eq 0 ] && set -- ""
    for settings in "$@"; do
      echo "## $tree ${settings:-defaults}" | tee -a "$OUT/kernel_times.txt"
      environment=""; schedule=""
      if [ "$tree" = "." ]; then schedule=$settings; else environment=$settings; fi
      (cd "$T" && env $environment PYTHONPATH=$B:/tmp/site:$T timeout 150 /usr/local/cuda/bin/ncu --csv \
        --metrics $metrics,launch__registers_per_thread -k regex:"contact|rut|boxed|fused" \
        python3 -m benchmarks.kernel_probe warp cuda:0 4096 $schedule > "$OUT/ncu.csv" 2> "$OUT/ncu.err")
      (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.kernel_times "$OUT/ncu.csv") | tee -a "$OUT/kernel_times.txt"
    done
    rm -f "$OUT/ncu.csv" ;;
  source)
    # Nsight Compute's source counters of Warp's cell kernels (instructions executed and thread instructions per SASS
    # instruction, with the CUDA line each came from: lineinfo on), one launch each, and the generated CUDA files, whose
    # comments name the Python line of each statement, in $OUT/source.tgz; ``python -m benchmarks.source_profile
    # source.tgz`` sums them by how often a warp runs each instruction
    export PYTHONPATH=/tmp/site:$R
    for kernel in ${3:-fused contact rut}; do
      timeout "${2:-100}" /usr/local/cuda/bin/ncu --section SourceCounters \
        --section LaunchStats --import-source yes -k regex:"${kernel}_kernel" --launch-skip 1 --launch-count 1 \
        -f -o "$OUT/src_$kernel" python3 -m benchmarks.kernel_probe warp cuda:0 4096 lineinfo=true \
        > "$OUT/ncu_src_$kernel.txt" 2>&1
      /usr/local/cuda/bin/ncu -i "$OUT/src_$kernel.ncu-rep" --page source --csv --print-source sass \
        > "$OUT/src_${kernel}_sass.csv" 2> "$OUT/src_${kernel}_sass.err"
      /usr/local/cuda/bin/ncu -i "$OUT/src_$kernel.ncu-rep" --page source --csv --print-source cuda \
        > "$OUT/src_${kernel}_cuda.csv" 2> "$OUT/src_${kernel}_cuda.err"
      /usr/local/cuda/bin/ncu -i "$OUT/src_$kernel.ncu-rep" --page details --csv > "$OUT/src_${kernel}_details.csv" 2>&1
      wc -c "$OUT"/src_${kernel}_*; head -c 600 "$OUT/src_${kernel}_sass.csv"; cat "$OUT/src_${kernel}_sass.err" | head -5
    done
    mkdir -p "$OUT/cu" && cp ~/.cache/warp/*/wp_*kernels*/*.cu "$OUT/cu/" 2>/dev/null
    # one file back (a call returns a handful): the CSVs, the ncu logs and the CUDA sources
    (cd "$OUT" && tar czf source.tgz src_*.csv ncu_src_*.txt cu && rm -rf src_* ncu_src_* cu) ;;
  variants)
    # this tree's Warp roofline under each of $3...: a schedule, field=value,... ("" = the defaults), one summary
    # line per row in variants.txt, each block headed by its schedule, written as each variant ends
    export PYTHONPATH=/tmp/site:$R
    limit=${2:-60}; shift; [ $# -ge 1 ] && shift
    for settings in "$@"; do
      echo "## variant: ${settings:-defaults}" >> "$OUT/variants.txt"
      timeout "$limit" python3 -m benchmarks roofline --devices cuda:0 --backends warp \
        ${settings:+--schedule "$settings"} --out "$OUT/v" > /dev/null 2>&1
      (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$OUT/v") >> "$OUT/variants.txt" 2>&1; rm -rf "$OUT/v"
    done
    grep -v "one wheel |\|device copy" "$OUT/variants.txt" ;;
  fused-split)
    # Warp's fused pass as one launch and split (split_fused), side by side, then the contact guard's tests (the
    # split's among them) on CUDA; $2, $3: their limits
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-200}" python3 -m benchmarks fused-split --devices cuda:0 --out "$OUT/fused_split" \
      > "$OUT/fused_split.txt" 2>&1
    (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$OUT/fused_split") | tee "$OUT/fused_split_summary.txt"
    TERRASIM_TEST_BACKENDS=numpy,warp-cpu,warp-cuda timeout "${3:-150}" python3 -m pytest -q -n 8 -p no:cacheprovider \
      --rootdir="$R" -c "$R/pyproject.toml" "$R/tests/test_contact_guard.py" > "$OUT/tests_guard.txt" 2>&1
    tail -4 "$OUT/tests_guard.txt" ;;
  recorded-launches)
    # Warp's launches replayed against packed anew, side by side (``benchmarks.recorded_launches``)
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-120}" python3 -m benchmarks recorded-launches --devices cuda:0 --out "$OUT/recorded_launches" \
      > "$OUT/recorded_launches.txt" 2>&1
    (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$OUT/recorded_launches") ;;
  contact-share)
    # what the cells in contact cost each cell kernel (wheel pressing beside wheel lifted clear), $3: the backends
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-120}" python3 -m benchmarks contact-share --devices cuda:0 --backends "${3:-warp}" \
      --out "$OUT/contact_share" > "$OUT/contact_share.txt" 2>&1
    (cd "$R" && PYTHONPATH=$R python3 -m benchmarks.summarise "$OUT/contact_share") ;;
  rigs)
    # particle-rig runs side by side on the card, each going on from its checkpoint where an earlier call (on the
    # same warm machine) left one: rigs LIMIT BACKEND JOB...; JOB = name/slips/cell/bin[/travel[/flags, + for a
    # space]], e.g. r25/0.2/0.0025/0.6,0.2,0.21/0.15/--half. The folders' files less the checkpoints come back in
    # $OUT/rigs.tar; call again with the same jobs until each log says its slips are done (timeout's SIGTERM: each
    # saves at its chunk's end, 60 s before the KILL)
    export PYTHONPATH=/tmp/site
    limit=$2; backend=$3; shift 3; mkdir -p /tmp/rigs
    for job in "$@"; do
      IFS=/ read -r name slips cell bin travel flags <<< "$job"
      timeout -k 60 "$limit" python3 -m terrasim particle-rig --cohesion 14850 --backend "$backend" --device cuda:0 \
        --distance "${travel:-0.15}" --slip="$slips" --cell-size "$cell" --bin "$bin" --out "/tmp/rigs/$name" \
        --resume --checkpoint-every 120 --progress-every 60 ${flags//+/ } >> "/tmp/rigs/$name.log" 2>&1 &
    done
    wait
    tar -cf "$OUT/rigs.tar" -C /tmp --exclude "checkpoint_*.npz" rigs
    nvidia-smi --query-gpu=name --format=csv,noheader
    for log in /tmp/rigs/*.log; do echo "== $log"; grep -v "^Warp\|Module\|^\[Taichi\]" "$log" | tail -4; done ;;
  extra)
    export PYTHONPATH=/tmp/site:$R
    timeout "${2:-150}" python3 -m benchmarks scm-rig --devices cuda:0 --backends warp --out "$OUT/scm" \
      > "$OUT/bench_scm.txt" 2>&1; tail -20 "$OUT/bench_scm.txt"
    timeout "${3:-120}" python3 -m benchmarks sweep-scaling --devices cuda:0 --out "$OUT/scaling" \
      > "$OUT/bench_scaling.txt" 2>&1; tail -12 "$OUT/bench_scaling.txt" ;;
esac
