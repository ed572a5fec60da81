# Issue 26's screening of --hint-use (rl_trainer/hint_use.py; docs/results.md, "How the
# agent takes a hint"): prior and kickstart on PickupLoc (100,000 frames, the committed
# Minigrid grid's budget, whose observation rows are the thesis's method at the same
# settings) with the oracle at f=1 and f=5, the always-wrong noisy oracle (q=1.0) and random
# hints, and on GoToObj (50,000 frames, where the baseline passes 90%) with the bad sources,
# which a prior must learn to distrust. 2 seeds; the baseline and observation rows are in
# results/minigrid (configs/results_minigrid.yaml), same settings.
#   rl-trainer sweep configs/hint_use_screen.yaml
#   rl-trainer report results/hint_use
out: results/hint_use
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1]
history: 4
plot: false
hint_quality: false
envs:
  BabyAI-PickupLoc-v0: {frames: 100_000}
  BabyAI-GoToObj-v0: {frames: 50_000}
methods:
  - {name: oracle f=1 prior, hints: oracle, hint_every: 1, hint_use: prior, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=1 kickstart, hints: oracle, hint_every: 1, hint_use: kickstart, envs: [BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0 prior, hints: noisy, noise: 1.0, hint_every: 1, hint_use: prior}
  - {name: noisy q=1.0 kickstart, hints: noisy, noise: 1.0, hint_every: 1, hint_use: kickstart}
  - {name: random prior, hints: random, hint_every: 1, hint_use: prior}
  - {name: random kickstart, hints: random, hint_every: 1, hint_use: kickstart}
  - {name: oracle f=5 prior, hints: oracle, hint_every: 5, hint_use: prior, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=5 kickstart, hints: oracle, hint_every: 5, hint_use: kickstart, envs: [BabyAI-PickupLoc-v0]}
  # a trust that depends on the state, where a scalar cannot tell good hints from bad
  - {name: noisy q=1.0 prior state, hints: noisy, noise: 1.0, hint_every: 1, hint_use: prior, prior_gate: state}
  - {name: oracle f=1 prior state, hints: oracle, hint_every: 1, hint_use: prior, prior_gate: state, envs: [BabyAI-PickupLoc-v0]}
