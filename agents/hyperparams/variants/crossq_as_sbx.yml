# A variant of CrossQ's PendubotTrack-v2 entry (agents/hyperparams/crossq.yml, SB3) for the
# SB3-against-SBX measurement (docs/rl.md, "The SBX back-end"): its hyperparameters with the
# exploration of its SBX twin (sbx_crossq.yml), so that the two back-ends train the same entry.
# Overrides, read as `pendubot train --config` reads them:
#   pendubot sweep --algos crossq --config crossq=agents/hyperparams/variants/crossq_as_sbx.yml --seeds 0,1,2 --timesteps 100000 --out DIR
# tests/test_sbx.py checks that with it the entry equals its SBX twin's.
PendubotTrack-v2:
  use_sde: false  # ours: sbx_crossq.yml's (SBX's actors have no gSDE)
  policy_kwargs: "dict(net_arch=[64, 64])"  # ours: sbx_crossq.yml's (no log_std_init: without gSDE the SB3 actor outputs its log std, as SBX's does)
