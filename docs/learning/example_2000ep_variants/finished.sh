# Sourced by the evaluate.sh scripts of docs/learning: finished RUN_DIR succeeds when the run
# has trained all its planned episodes (the newest checkpoint's total_episodes), else says
# "skip" on stderr and fails.
finished() {  # run folder: all planned episodes trained
  local r=$1 planned done_
  [ -f $r/train.csv ] || return 1
  planned=$(python3 -c "import json;print(json.load(open('$r/checkpoints/'+open('$r/checkpoints/LATEST').read().strip()+'/state.json'))['total_episodes'])" 2>/dev/null)
  done_=$(tail -1 $r/train.csv | cut -d, -f2)
  [ "$done_" = "$planned" ] || { echo "skip $r: $done_ of $planned episodes" >&2; return 1; }
}
