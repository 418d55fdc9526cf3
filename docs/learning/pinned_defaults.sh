# The defaults before docs/learning.md §25 made §24's setting the default, as --set arguments.
# The study scripts written before it (example_2000ep_variants/run.sh, paper_setup/run.sh)
# put them before their variant's own, so that every variant trains what it trained then: a
# later --set wins, so a variant that sets a key overrides its pin. Sourced, not run.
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
)
