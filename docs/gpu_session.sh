#!/usr/bin/env bash
# The GPU work the open issues still need, one stage per device call (each well under 10 minutes).
# On the device machine, after ../shared/device/README.md's three boot calls:
#   . /tmp/hexdesign-env.sh && bash docs/gpu_session.sh <stage>      (results under $OUT)
# Stages: visit (= check, loss, headline until VISIT_END) | first (= tests, loss, sim) | check (= tests, then failed ones alone) | tests | loss | randomization | mlflow | calibrate | sim | train | tf32 | profile | paper | quick | batch | headline | paper-compare | study | compare | learn | best | diag | fidelity
# Next visit, in this order (each line one device call, well under 10 minutes; the machine goes back 30 s after a
# call, so have every command ready):
#   1-2. the two boot calls of docs/device_boot2.sh (warp and MLflow repacked with xz; ../shared/device/README.md's three
#      calls work too, MLflow then carried on its own: [".device/whl", ".device/mlflow"] and mlflow-lite):
#      call 1 carry [".device/b1"] `bash .device/b1/boot.sh` (add `&& bash docs/gpu_session.sh mlflow-lite` for issue 19
#      item 4 without warp when the budget allows);
#      call 2 carry [".device/b2"] `bash .device/b2/boot.sh && . /tmp/hexdesign-env.sh && bash docs/gpu_session.sh check`
#      (about 2 minutes: the GPU tests in one process, then each failed test's variants again alone); on a short visit
#      (under 15 minutes of device time left) call 2 does it all: `E=$(( $(date +%s) + T - 20 )); bash .device/b2/boot.sh &&
#      . /tmp/hexdesign-env.sh && VISIT_END=$E bash docs/gpu_session.sh visit` with timeout_s T (check, loss, headline).
#      tests/test_evaluation_gpu.py checks score, policy and curve digests bitwise against tests/data/gpu_score.json
#      (recorded on an H200, 2026-12-25): on an H100 a pass is the cross-card check; the H200 run of 2026-12-25 failed
#      only test_graphed_update_equals_eager_update[True-torchrl-False] (fixed since on the CPU: rerun it first). The failed-alone variants tell a cascade (2026-12-17,
#      H100: 5 failed, docs/results/2026-12-17-h100/gpu_tests.txt), a stream race (only the synced variant passes) or
#      the specialised kernel (only the generic one passes) apart. Then `LOSS_ONLY=native,compiled_tf32 bash docs/gpu_session.sh
#      loss` (issue 18 items 1-2; all six variants when the budget allows: a faster update speeds every later visit's
#      study), then the headline with what is left (STUDY_BUDGET=<seconds> below the call's timeout).
#   3. (warm, carry nothing; each later call starts `. /tmp/hexdesign-env.sh &&`)
#      CALIB_TIMEOUT=540 bash docs/gpu_session.sh calibrate --only ours,aerial_gym,discrete_rk4 evaluation=paper
#      (issue 20: the paper protocol for the final candidates; resumes when rerun, a cut-off setting from its last
#      halving boundary; on a later visit copy $OUT/calib here to .calib/ and carry [".calib"] with CALIB_IN=.calib)
#   4.. bash docs/gpu_session.sh headline   (issue 21; tracked in MLflow, its store back as $OUT/mlflow.tgz -> .study/; resumes from the committed docs/results/study/paper_task_b.db,
#      converted to the budget ledger on 2026-12-16 and so with feasible_only, or a newer .study/paper_task_b.db carried
#      with [".study"]; after the visit copy $OUT/paper_task_b.db to both; tests/test_migrate.py checks it resumes). Then: fidelity (issue 17 item 3), randomization (issue 20 item 3).
#   when the headline study is done: paper-compare (issue 21 item 3; about 2 calls per design on an H100; a visit's
#      $OUT/compare.tgz goes to .compare/ here and comes back with carry [".compare", ".study"])
# The headline study's storage travels: a visit's $OUT/paper_task_b.db goes to .study/ here (git-ignored,
# copied to docs/results/study/ when committed) and comes back as the next call's carry [".study"].
set -o pipefail
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
run() { "$@" 2>&1 | tr '\r' '\n' | grep -v "^Warp\|Module\|^     \"" | awk 'NR % 50 == 0 || !/epoch\/s|eval\/s/'; }
case "$1" in
  first)   # the first call after the boot: GPU tests (records gpu_score.json), the loss candidates, the simulator step
           bash "$0" tests; bash "$0" sim; bash "$0" loss ;;
  visit)   # one call does a short visit's work in order, each stage's results under $OUT as it ends (a call cut off keeps
           # them): check, the loss candidates (LOSS_ONLY, default native,compiled_tf32), then the headline study paused
           # before VISIT_END (epoch seconds: the call's own end, e.g. $(( $(date +%s) + 560 ))) when 5 minutes are left
           end=${VISIT_END:?VISIT_END=<epoch seconds> the call must end by}
           bash "$0" check; LOSS_ONLY=${LOSS_ONLY:-native,compiled_tf32} bash "$0" loss
           left=$(( end - $(date +%s) - 25 )); echo "visit: ${left} s left for the headline study"
           [ "$left" -ge 300 ] && STUDY_BUDGET=$left STUDY_TIMEOUT=$(( left + 15 )) bash "$0" headline; true ;;
  tests)   run python3 -m pytest -q -m gpu tests -p no:cacheprovider | tee "$OUT/gpu_tests.txt" ;;
  check)   # the GPU tests in one process (about a minute), then each failed test's variants again alone
           bash "$0" tests; failed=$(grep -o "^FAILED [^ ]*" "$OUT/gpu_tests.txt" | cut -d' ' -f2 | sed 's/\[.*//' | sort -u | tr '\n' ' ')
           [ -z "$failed" ] || TESTS="$failed" bash "$0" tests-alone ;;
  tests-alone) # each GPU test in a process of its own (a failure in one cannot leave CUDA state that fails the next)
           for t in $(python3 -m pytest -q -m gpu --co ${TESTS:-tests/test_rl_gpu.py tests/test_sim_gpu.py} -p no:cacheprovider | grep ::); do
             echo "== $t"; timeout ${TEST_TIMEOUT:-120} python3 -m pytest -q -m gpu "$t" -p no:cacheprovider 2>&1 | grep -E "passed|failed|Error|^E  |FAILED" | head -${TEST_LINES:-8}
           done | tee "$OUT/gpu_tests_alone.txt" ;;
  sim)     run python3 -m hexdesign.apps.bench target=sim device=cuda 'sizes=[4096,65536,1048576]' steps=300 hydra.run.dir=/tmp/b_sim
           cp /tmp/b_sim/summary.json "$OUT/bench_sim.json" ;;                                        # issue 3
  train)   shift; tag=$(echo "$*" | tr -c 'a-z0-9_\n' '_')                                                # extra overrides, e.g. ppo.fused_adam=false
           run python3 -m hexdesign.apps.bench target=train device=cuda 'train_runs=[1,4,8,32]' "$@" hydra.run.dir=/tmp/b_train
           cp /tmp/b_train/summary.json "$OUT/bench_train${tag:+_$tag}.json" ;;                       # issue 4
  tf32)    # issue 18: the training bench with TF32 matrix products (cuBLAS override) next to the default, same machine
           run python3 -m hexdesign.apps.bench target=train device=cuda 'train_runs=[4,8]' hydra.run.dir=/tmp/b_fp32
           TORCH_ALLOW_TF32_CUBLAS_OVERRIDE=1 run python3 -m hexdesign.apps.bench target=train device=cuda 'train_runs=[4,8]' hydra.run.dir=/tmp/b_tf32
           cp /tmp/b_fp32/summary.json "$OUT/bench_train_fp32.json"; cp /tmp/b_tf32/summary.json "$OUT/bench_train_tf32.json" ;;
  loss)    # issue 18 items 1-2: the native loss, torchrl's ClipPPOLoss over the stacked runs, each through torch.compile
           # (inductor), the compiled native loss with TF32 matrix products, and with inductor's GEMM autotuning (Triton
           # templates with fused epilogues), each inside the captured update, same machine; one JSON of all variants,
           # rewritten after each ($OUT holds at most 8 files; a call cut off keeps what it measured). LOSS_ONLY=a,b picks some
           for v in "native:ppo.loss_impl=native" "torchrl:ppo.loss_impl=torchrl" "compiled:ppo.compile_loss=true" \
                    "torchrl_compiled:ppo.loss_impl=torchrl ppo.compile_loss=true" "compiled_tf32:ppo.compile_loss=true ppo.matmul_precision=high" \
                    "autotune_tf32:ppo.compile_loss=true ppo.compile_mode=max-autotune-no-cudagraphs ppo.matmul_precision=high"; do
             [ -n "$LOSS_ONLY" ] && [[ ",$LOSS_ONLY," != *",${v%%:*},"* ]] && continue
             run python3 -m hexdesign.apps.bench target=train device=cuda 'train_runs=[4,8]' train_reference=false ${v#*:} \
                 hydra.run.dir=/tmp/b_loss_${v%%:*}
             python3 -c "import json, glob, os; print(json.dumps({os.path.basename(d)[7:]: json.load(open(d + '/summary.json')) \
for d in sorted(glob.glob('/tmp/b_loss_*')) if os.path.exists(d + '/summary.json')}, indent=1))" > "$OUT/bench_train_loss.json"
           done ;;
  mlflow)  # issue 19 item 4: MLflow's client from the carried .device/mlflow (docs/device_mlflow.sh), checked with a tracked run
           [ -d .device/mlflow ] && python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site .device/mlflow/*.whl
           run python3 -c "from hexdesign.tracking.config import TrackingConfig; from hexdesign.tracking.mlflow_tracker import MlflowTracker; \
from hexdesign.optimize.objective import Outcome; t = MlflowTracker(TrackingConfig(tracking_uri='sqlite:///outputs/mlflow.db', artifact_root='outputs/mlartifacts')); \
print('mlflow ok, run', t.log_evaluation('device check', [0.5], Outcome(1.0)))" | tee "$OUT/mlflow_check.txt" ;;
  mlflow-lite) # issue 19 item 4 on a machine that got no further than its first call: MLflow's client and a tracked
           # (analytic) study, no warp needed; after docs/device_boot2.sh's call 1 (its /tmp/site), or from .device/whl +
           # .device/mlflow carried (pip-installed here)
           [ -d .device/whl ] && python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site .device/whl/*.whl .device/mlflow/*.whl
           export PYTHONPATH=/tmp/site:$PWD:$PWD/plugins${PYTHONPATH:+:$PYTHONPATH}
           bash "$0" mlflow
           run python3 -m hexdesign.apps.optimize experiment=analytic tracking=mlflow tracking.tracking_uri=sqlite:///$OUT/mlflow.db tracking.artifact_root=/tmp/art \
               optimizer.storage=sqlite:///$OUT/analytic.db hydra.run.dir=/tmp/o_analytic | tail -8 | tee "$OUT/mlflow_study.txt" ;;
  profile) shift; run python3 docs/diagnostics/profile_update.py ${RUNS:-4} "$@" | tee "$OUT/profile_${RUNS:-4}.txt" ;;
  paper)   shift; d=${DESIGN:-planar}_$(echo "$*" | md5sum | cut -c1-8)                              # extra overrides after the stage name
           run timeout ${PAPER_TIMEOUT:-560} python3 -m hexdesign.apps.evaluate tracking=none design=${DESIGN:-planar} task=task_b evaluation=paper \
               sim.device=cuda "$@" hydra.run.dir=/tmp/e_paper_$d   # issue 4 (a folder per design and overrides: another run in it is refused)
           for f in summary.json training_curves.png training_curves.csv; do cp /tmp/e_paper_$d/$f "$OUT/paper_${DESIGN:-planar}_$f"; done ;;
  quick)   shift; d=${DESIGN:-planar}_$(echo "$*" | md5sum | cut -c1-8); run python3 -m hexdesign.apps.evaluate tracking=none design=${DESIGN:-planar} task=task_b evaluation=quick sim.device=cuda \
               "$@" hydra.run.dir=/tmp/e_quick_$d                 # issue 4: about a minute?
           for f in summary.json training_curves.png; do cp /tmp/e_quick_$d/$f "$OUT/quick_${DESIGN:-planar}_$f"; done ;;
  batch)   run python3 -m hexdesign.apps.bench target=batch device=cuda batch_q=8 hydra.run.dir=/tmp/b_batch
           cp /tmp/b_batch/summary.json "$OUT/bench_batch.json" ;;                                    # issue 5
  fidelity) shift  # issue 17 item 3: cheap scores (800 epochs, quick) against the paper protocol over 12 designs, two seed sets;
           # appends each design's result to $OUT's fidelity.jsonl (carry it back to resume: FIDELITY_IN=<dir with fidelity.jsonl>)
           mkdir -p /tmp/fidelity; [ -n "$FIDELITY_IN" ] && cp "$FIDELITY_IN/fidelity.jsonl" /tmp/fidelity/ 2>/dev/null
           run timeout ${FIDELITY_TIMEOUT:-560} python3 docs/diagnostics/fidelity.py --out /tmp/fidelity --random 8 --seed-sets 2 --batch 6 "$@"
           python3 docs/diagnostics/fidelity.py --out /tmp/fidelity --report-only > /dev/null 2>&1
           cp /tmp/fidelity/fidelity.jsonl /tmp/fidelity/fidelity.md "$OUT/" 2>/dev/null; true ;;
  calibrate) shift  # issue 20: docs/diagnostics/calibrate.py; resumes from /tmp/calib on a warm machine, or from a carried
           # CALIB_IN=<dir holding calibration/> (a visit's $OUT/calib, its settings' results and checkpoints) on a new one
           mkdir -p /tmp/calib; [ -n "$CALIB_IN" ] && cp -rn "$CALIB_IN/calibration" /tmp/calib/ 2>/dev/null
           run timeout 580 python3 docs/diagnostics/calibrate.py --out /tmp/calib --jobs 3 --timeout ${CALIB_TIMEOUT:-520} "$@"
           mkdir -p "$OUT/calib"; cp -r /tmp/calib/calibration "$OUT/calib/"; cp /tmp/calib/calibration.md /tmp/calib/calibration.csv "$OUT/" 2>/dev/null; true ;;
  headline) shift  # issue 21: the paper's task B study at quick, 8 designs trained together, across visits (storage in .study/);
           # tracked in MLflow where its client is here (docs/device_boot2.sh): outputs/mlflow.db and its artifacts travel
           # packed as $OUT/mlflow.tgz, back as .study/mlflow.tgz
           mkdir -p outputs; [ -f outputs/paper_task_b.db ] || cp "$(ls -t .study/paper_task_b.db docs/results/study/paper_task_b.db 2>/dev/null | head -1)" outputs/
           trk=tracking=none; python3 -c "import mlflow" 2>/dev/null && trk=tracking=mlflow
           [ -f .study/mlflow.tgz ] && [ ! -f outputs/mlflow.db ] && tar -xzf .study/mlflow.tgz
           # it pauses before a batch that would end past STUDY_BUDGET s (at the last batch's pace; a batch cut off at
           # quick, one halving stage, loses all its training); timeout -s INT only backs that up (call timeout_s 600)
           run timeout -s INT ${STUDY_TIMEOUT:-580} python3 -m hexdesign.apps.optimize experiment=paper_task_b evaluation=quick $trk \
               optimizer.batch_size=${HEADLINE_Q:-8} heartbeat_s=20 stop_after_s=${STUDY_BUDGET:-540} hydra.run.dir=/tmp/o_headline "$@"
           cp outputs/paper_task_b.db "$OUT/"; cp /tmp/o_headline/summary.json /tmp/o_headline/history.csv /tmp/o_headline/best_so_far.png "$OUT/" 2>/dev/null
           [ -f outputs/mlflow.db ] && tar -czf "$OUT/mlflow.tgz" outputs/mlflow.db outputs/mlartifacts 2>/dev/null
           true ;;
  paper-compare) shift  # issue 21 item 3: the paper's §IV on task B at the paper protocol (8 seeds, 800/800/3200), R = 4, one batch
           # per design (32 runs, so each halving stage fits a call); run it again until summary.md comes back: it resumes from
           # /tmp/c_paper on a warm machine, or on a new one from a carried .compare/compare.tgz (a visit's $OUT/compare.tgz);
           # the optimized design is the headline study's best (run it when the study is done: a new best starts over)
           mkdir -p /tmp/c_paper outputs; [ -f .compare/compare.tgz ] && [ ! -d /tmp/c_paper/checkpoints ] && tar -xzf .compare/compare.tgz -C /tmp/c_paper
           [ -f outputs/paper_task_b.db ] || cp "$(ls -t .study/paper_task_b.db docs/results/study/paper_task_b.db 2>/dev/null | head -1)" outputs/
           run timeout -s INT ${COMPARE_TIMEOUT:-540} python3 -m hexdesign.apps.compare compare=paper 'compare.tasks=[task_b]' compare.repeats=${REPEATS:-4} \
               compare.batching=per_design compare.evaluation.name=paper compare.evaluation.seeds=8 'compare.evaluation.keep=[6,4,1]' \
               compare.cross_task=false compare.sensitivity.enabled=false compare.tracking.enabled=false hydra.run.dir=/tmp/c_paper "$@"
           tar -czf "$OUT/compare.tgz" -C /tmp/c_paper checkpoints 2>/dev/null
           cp /tmp/c_paper/summary.md /tmp/c_paper/summary.csv /tmp/c_paper/significance.csv /tmp/c_paper/results.csv "$OUT/" 2>/dev/null; true ;;
  study)   run python3 -m hexdesign.apps.optimize experiment=paper_task_b evaluation=quick tracking=none optimizer.batch_size=8 \
               'optimizer.stages=[{name: bo, kind: gp, budget: 24, n_startup: 8},{name: cmaes, kind: cmaes, budget: 8, popsize: 8}]' \
               hydra.run.dir=/tmp/o_study                                                              # issue 5 (resumes when re-run)
           cp /tmp/o_study/summary.json /tmp/o_study/history.csv /tmp/o_study/best_so_far.png "$OUT/" ;;
  randomization) shift  # issue 20 item 3: compare=randomization (baselines and the centre design trained with and without
           # domain randomization, measured on the same scaled airframes); resumes each batch from its checkpoint, on a warm
           # machine from /tmp/c_dr, on a new one from a carried DR_IN=<dir holding checkpoints/> (a visit's $OUT/dr)
           mkdir -p /tmp/c_dr; [ -n "$DR_IN" ] && cp -rn "$DR_IN/checkpoints" /tmp/c_dr/ 2>/dev/null
           run timeout -s INT ${DR_TIMEOUT:-560} python3 -m hexdesign.apps.compare compare=randomization compare.tracking.enabled=false "$@" \
               hydra.run.dir=/tmp/c_dr
           mkdir -p "$OUT/dr"; cp -r /tmp/c_dr/checkpoints "$OUT/dr/" 2>/dev/null
           cp /tmp/c_dr/summary.md /tmp/c_dr/summary.csv /tmp/c_dr/results.csv "$OUT/" 2>/dev/null; true ;;
  compare) # the optimized design: the study stage's best when it ran on this machine, else the centre of the design space
           opt=(compare.optimized.study=null 'compare.optimized.xi=[0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5,0.5]')
           [ -f outputs/paper_task_b.db ] && opt=(compare.optimized.study=paper_task_b)
           run python3 -m hexdesign.apps.compare compare=paper 'compare.tasks=[task_b]' compare.repeats=2 "${opt[@]}" compare.evaluation.name=quick \
               'compare.evaluation.seeds=4' 'compare.evaluation.epochs=[1200]' 'compare.evaluation.keep=[1]' compare.tracking.enabled=false \
               compare.sensitivity.enabled=false compare.cross_task=false hydra.run.dir=/tmp/c_quick      # issue 6
           cp /tmp/c_quick/summary.md /tmp/c_quick/summary.csv "$OUT/" ;;
  learn)   # issue 4, the hover trap: 8 seeds x 800 epochs for each override set given after the stage name
           shift; i=0; for o in "${@:-ppo.kl_schedule=minibatch}"; do i=$((i+1))
             run python3 -m hexdesign.apps.evaluate tracking=none design=planar task=task_b evaluation=quick evaluation.seeds=8 "evaluation.epochs=[${EPOCHS:-800}]" \
                 'evaluation.keep=[1]' $o sim.device=cuda hydra.run.dir=/tmp/l_$i
             echo "$o" > /tmp/l_$i/overrides.txt
             for f in summary.json training_curves.png policy.pt; do cp /tmp/l_$i/$f "$OUT/learn_${i}_$f"; done; done ;;
  best)    # issue 4: the paper protocol (timed) with the learn stage's best override set (median over seeds)
           o=$(python3 docs/diagnostics/best_overrides.py /tmp/l_*) || exit 3; echo "best override set: $o" | tee "$OUT/best_overrides.txt"
           run timeout ${BEST_TIMEOUT:-560} python3 -m hexdesign.apps.evaluate tracking=none design=planar task=task_b evaluation=paper $o sim.device=cuda \
               hydra.run.dir=/tmp/e_best | tee "$OUT/paper_best.log"
           cp /tmp/e_best/summary.json "$OUT/paper_best_summary.json"; cp /tmp/e_best/training_curves.png "$OUT/paper_best_curves.png" ;;
  diag)    # issue 4: does the GPU path learn what the CPU path learns? (smoke task, then task B without fast math / graphs)
           ev() { tag=$1; shift; run python3 -m hexdesign.apps.evaluate tracking=none design=planar sim.device=cuda hydra.run.dir=/tmp/d_$tag "$@"
                  for f in summary.json training_curves.png policy.pt; do cp /tmp/d_$tag/$f "$OUT/diag_${tag}_$f"; done; }
           ev smoke evaluation=smoke sim.device=cuda
           ev b_exact task=task_b evaluation=quick evaluation.seeds=4 'evaluation.epochs=[600]' 'evaluation.keep=[1]' \
               sim.fast_math=false sim.cuda_graph=false ppo.cuda_graph=false ;;
  *) echo "usage: $0 tests|mlflow|calibrate|sim|train|tf32|profile|paper|quick|batch|headline|study|compare|learn|best|diag"; exit 2 ;;
esac
