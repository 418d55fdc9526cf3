# Sourced by the evaluate.sh scripts of docs/learning: curves_input DIR RUN... makes a
# temporary folder (its path on stdout) with one run folder per DIR/<RUN>_seed<S>_train.csv,
# holding that train.csv with its scheme column renamed to RUN, so that `mahdrl plot
# curves --input FOLDER` draws one line per variant (mean over seeds, 95 % band).
curves_input() {
  local D=$1 P run f s; shift
  P=$(mktemp -d)
  for run in "$@"; do
    for f in $D/${run}_seed*_train.csv; do
      [ -f $f ] || continue
      s=${f%_train.csv}; s=${s##*_seed}
      mkdir -p $P/${run}_seed$s
      sed "2,\$s/^mahdrl,/$run,/" $f > $P/${run}_seed$s/train.csv
    done
  done
  echo $P
}
