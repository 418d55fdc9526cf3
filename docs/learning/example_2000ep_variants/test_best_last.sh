# Sourced by the evaluate.sh scripts of docs/learning that test validated runs:
# test_best_last DIR RUN... tests every finished runs/study_var/<RUN>/seed<S> (S = 1–6) on
# the 10 episodes of --seed 77 with the run's own config.toml, twice: the best validated
# policy (schemes.test_checkpoint = "best") into …/seed<S>_eval_best and the last one
# (--set 'schemes.test_checkpoint="last"') into …/seed<S>_eval_last (each skipped where its
# episodes.csv exists). It copies each run's train.csv, validate.csv and both eval.csv into
# DIR as <RUN>_seed<S>_{train,validate,eval_best_seed77,eval_last_seed77}.csv, each test's
# mean data per WN into DIR/wn_data_seed77.csv, and writes DIR/gate_best_seed77.csv and
# DIR/gate_last_seed77.csv. Needs $M (the binary); run from the repository root.
# test_once RUN_DIR OUT SCHEMES [ARG...]: the test stage of RUN_DIR on the 10 episodes of
# --seed 77 with its own config.toml and ARG... (e.g. --set …) into OUT, unless
# OUT/episodes.csv exists.
test_once() {
  local r=$1 o=$2 schemes=$3; shift 3
  [ -f $o/episodes.csv ] || $M --threads 1 eval --config $r/config.toml "$@" --checkpoint $r \
    --schemes $schemes --seed 77 --episodes 10 --out $o --force > /dev/null
}
# test_mshield RUN_DIR OUT POLICY: test_once of RUN_DIR's POLICY ("best" or "last") with the
# mutual separation shield at test (what the defaults test with since docs/learning.md §25).
test_mshield() {
  test_once $1 $2 mahdrl --set "schemes.test_checkpoint=\"$3\"" \
    --set schemes.separation_shield=true --set 'schemes.shield_rule="mutual"' 2> /dev/null
}
# test_mshield_runs POLICY RUN...: test_mshield of POLICY for every finished
# runs/study_var/<RUN>/seed<S> (S = 1–6, or $SEEDS) into …/seed<S>_eval_<POLICY>_mshield; sets
# labels=(<RUN>_seed<S>=<that folder> …) for gate.py.
test_mshield_runs() {
  local policy=$1 run s r; shift
  . docs/learning/example_2000ep_variants/finished.sh
  labels=()
  for run in "$@"; do
    for s in ${SEEDS:-1 2 3 4 5 6}; do
      r=runs/study_var/$run/seed$s
      finished $r 2> /dev/null || continue
      test_mshield $r ${r}_eval_${policy}_mshield $policy
      labels+=("${run}_seed$s=${r}_eval_${policy}_mshield")
    done
  done
}
test_best_last() {
  local D=$1 run s r best=() last=(); shift
  . docs/learning/example_2000ep_variants/finished.sh
  for run in "$@"; do
    for s in 1 2 3 4 5 6; do
      r=runs/study_var/$run/seed$s
      finished $r || continue
      test_once $r ${r}_eval_best mahdrl
      test_once $r ${r}_eval_last mahdrl --set 'schemes.test_checkpoint="last"'
      best+=("${run}_seed$s=${r}_eval_best")
      last+=("${run}_seed$s=${r}_eval_last")
      cp $r/train.csv $D/${run}_seed${s}_train.csv
      cp $r/validate.csv $D/${run}_seed${s}_validate.csv
      cp ${r}_eval_best/eval.csv $D/${run}_seed${s}_eval_best_seed77.csv
      cp ${r}_eval_last/eval.csv $D/${run}_seed${s}_eval_last_seed77.csv
    done
  done
  python3 docs/learning/example_2000ep_variants/gate.py 4 2123 "${best[@]}" > $D/gate_best_seed77.csv
  python3 docs/learning/example_2000ep_variants/gate.py 4 2123 "${last[@]}" > $D/gate_last_seed77.csv
  python3 - "${best[@]}" "${last[@]}" > $D/wn_data_seed77.csv <<'PY'
import sys
import pandas as pd
print("run,policy,wn1,wn2,wn3,wn4")
for arg in sys.argv[1:]:
    label, path = arg.split("=", 1)
    t = pd.read_csv(f"{path}/wn_trace.csv")
    t = t[t.scheme == "mahdrl"]
    per_wn = t.groupby(["episode", "wn"]).data.sum().groupby("wn").mean()
    policy = path.rsplit("_", 1)[1]
    print(label, policy, *(f"{per_wn.get(w, 0.0):.2f}" for w in range(1, 5)), sep=",")
PY
}
# gate_vs_greedy OUT LABEL=DIR...: gate.py at 0.9 × the mean greedy C_total of the first
# LABEL's test (it must have played greedy beside mahdrl), greedy's own row last, into OUT:
# the gate on the layouts the learners were not tuned on.
gate_vs_greedy() {
  local out=$1 greedy; shift
  greedy=$(python3 -c "import pandas as p; e=p.read_csv('${1#*=}/episodes.csv'); print(e[e.scheme=='greedy'].c_total.mean())")
  python3 docs/learning/example_2000ep_variants/gate.py 4 $(python3 -c "print(0.9*$greedy)") \
    "$@" "greedy=${1#*=}@greedy" > $out
}
