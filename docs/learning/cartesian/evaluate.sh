#!/bin/bash
# Tests every finished run of docs/learning.md §21: 10 episodes of --seed 77, the
# deterministic test stage, with the run's own config.toml (the layouts' runs also test
# greedy and random there), into runs/study_var/<variant>/seed<S>_eval; then the gate table
# (every constraint met, and C_total >= 2123 on the network example or >= 0.9 x greedy on a
# layout, per test episode) and summarise.py. Binary: $MAHDRL (default runs/study_var/mahdrl).
# From the repository root.
M=${MAHDRL:-runs/study_var/mahdrl}
D=docs/learning/cartesian
G=docs/learning/example_2000ep_variants/gate.py
. docs/learning/example_2000ep_variants/finished.sh
example=() layout2=() layout3=()
for run in cart_pot100_logwdc3 cart_pot300_logwdc3 cart_pot500_logwdc3 demo50_bc100_cart_offsets_slot_keep_decay1000 \
           layout2_cart layout3_cart; do
  for s in 1 2 3 4 5 6; do
    r=runs/study_var/$run/seed$s
    finished $r || continue
    schemes=mahdrl
    case $run in layout*) schemes=mahdrl,greedy,random ;; esac
    [ -f ${r}_eval/episodes.csv ] || $M --threads 1 eval --config $r/config.toml --checkpoint $r \
      --schemes $schemes --seed 77 --episodes 10 --out ${r}_eval --force > /dev/null
    case $run in
      layout2_cart) layout2+=("${run}_seed$s=${r}_eval") ;;
      layout3_cart) layout3+=("${run}_seed$s=${r}_eval") ;;
      *) example+=("${run}_seed$s=${r}_eval") ;;
    esac
  done
done
# the affine pair of cart_pot300_logwdc3's seed 3 (§17 tested seeds 1, 2, 4 into this pattern)
r=runs/study_var/pot300_logwdc3/seed3
if finished $r && [ ! -f runs/study_var/pot300_logwdc3_seed3_eval_mean/episodes.csv ]; then
  $M --threads 1 eval --config $r/config.toml --checkpoint $r --schemes mahdrl --seed 77 \
    --episodes 10 --out runs/study_var/pot300_logwdc3_seed3_eval_mean --force > /dev/null
fi
[ -f runs/study_var/pot300_logwdc3_seed3_eval_mean/episodes.csv ] && \
  example+=("pot300_logwdc3_seed3=runs/study_var/pot300_logwdc3_seed3_eval_mean")
[ ${#example[@]} -gt 0 ] && python3 $G 4 2123 "${example[@]}" > $D/gate_example_seed77.csv
# the layouts' target: 0.9 x greedy's mean C_total on the same episodes (§15: 1932.2, 2347.3)
for L in 2 3; do
  arr="layout$L[@]"; set -- "${!arr}"
  [ $# -gt 0 ] || continue
  greedy=$(python3 -c "
import csv,sys; r=[float(x['c_total']) for x in csv.DictReader(open('${1#*=}/episodes.csv')) if x['scheme']=='greedy']
print(0.9*sum(r)/len(r))")
  python3 $G 4 $greedy "$@" "greedy_layout$L=${1#*=}@greedy" > $D/gate_layout${L}_seed77.csv
done
cat $D/gate_*_seed77.csv
python3 $D/summarise.py
