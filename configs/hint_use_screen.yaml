# Issue 26's screening of --hint-use (rl_trainer/algos/hint_use.py; docs/hint-use.md): prior and
# kickstart with the oracle at f=1 on PickupLoc (100,000 frames, the committed Minigrid
# grid's budget, whose baseline and observation rows are the thesis's method at the same
# settings: results/minigrid, configs/results_minigrid.yaml), the always-wrong noisy oracle
# (q=1.0) and random hints on GoToObj (50,000 frames, where the baseline passes 90%: a bad
# source costs something there), which the agent must learn to ignore, and the modes at f=5
# on PickupLoc. 2 seeds (the selection seeds; seed 2 is held out for the default). Cut to what a shared 2-core machine ran in an hour beside other
# work; the hint quality is off (the oracle's figure is 1 by construction).
#   rl-trainer sweep configs/hint_use_screen.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use
# The prior as these runs were made, its head start kept (--prior-decay 0; docs/hint-use.md)
prior_decay: 0
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1]
history: 4
plot: false
hint_quality: false
envs:
  BabyAI-PickupLoc-v0: {frames: 100_000, eval_every: 20_000}
  BabyAI-GoToObj-v0: {frames: 50_000, eval_every: 10_000}
methods:
  # the baseline again, for its greedy evaluation (the figure a withheld success compares with)
  - {name: baseline, hints: none}
  - {name: oracle f=1 prior, hints: oracle, hint_every: 1, hint_use: prior, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=1 kickstart, hints: oracle, hint_every: 1, hint_use: kickstart, envs: [BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0 prior, hints: noisy, noise: 1.0, hint_every: 1, hint_use: prior, envs: [BabyAI-GoToObj-v0]}
  - {name: random prior, hints: random, hint_every: 1, hint_use: prior, envs: [BabyAI-GoToObj-v0]}
  - {name: noisy q=1.0 kickstart, hints: noisy, noise: 1.0, hint_every: 1, hint_use: kickstart, envs: [BabyAI-GoToObj-v0]}
  - {name: random kickstart, hints: random, hint_every: 1, hint_use: kickstart, envs: [BabyAI-GoToObj-v0]}
  - {name: oracle f=5 prior, hints: oracle, hint_every: 5, hint_use: prior, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=5 kickstart, hints: oracle, hint_every: 5, hint_use: kickstart, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=5 prior+kickstart, hints: oracle, hint_every: 5, hint_use: prior+kickstart, envs: [BabyAI-PickupLoc-v0]}
