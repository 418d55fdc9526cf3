# The defaults before docs/learning.md §25 made §24's setting the default: the twelve keys §25
# changed, as --set arguments. The study scripts written before it (example_2000ep_variants/
# run.sh, paper_setup/run.sh) put them before their variant's own, so that every variant
# trains what it trained then: a later --set wins, so a variant that sets a key overrides its
# pin. A binary that predates §25 (it does not know schemes.shield_stages) has these values
# as its defaults and gets no pins. A binary that knows reward.potential_form (§26) also gets
# "invariant", the form that variants setting κ > 0 without a form trained with, so that they
# keep training with it whatever the default becomes. Sourced, not run: pinned_defaults
# BINARY sets DEFAULTS_BEFORE_S25.
pinned_defaults() {
  DEFAULTS_BEFORE_S25=()
  grep -qa shield_stages "$1" || return 0
  DEFAULTS_BEFORE_S25=(
    --set 'reward.xi=[2000,0.01,1e-6,1]'
    --set 'reward.wdc_form="cumulative"'
    --set reward.potential_weight=0
    --set 'sac.speed_map="affine"'
    --set observe.slot_index=false
    --set observe.wn_offsets=false
    --set train.validate_every=0
    --set train.validate_episodes=5
    --set 'schemes.test_checkpoint="last"'
    --set schemes.separation_shield=false
    --set 'schemes.shield_rule="ordered"'
    --set 'schemes.shield_stages="all"'
  )
  if grep -qa potential_form "$1"; then
    DEFAULTS_BEFORE_S25+=(--set 'reward.potential_form="invariant"')
  fi
  # §27 made the lasting term (κ_L = 100) and the full owed the defaults: the values before.
  if grep -qa potential_owed "$1"; then
    DEFAULTS_BEFORE_S25+=(--set reward.potential_lasting_weight=0 --set 'reward.potential_owed="share"')
  fi
}
