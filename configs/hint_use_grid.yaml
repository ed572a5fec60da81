# Issue 26's full grid for the mode that earned it in the screen: the prior, with its head
# start falling over 10% of the budget's hinted steps (--prior-decay 0.1, chosen on the
# screen's seeds: configs/hint_use_decay.yaml). OpenDoor first, then PickupLoc, both at the
# committed Minigrid grid's 100,000 frames (results/minigrid has their observation rows;
# the issue asks for 500,000, which would take this 2-core machine about 10 hours for the
# 42 runs) × 3 seeds: the baseline against the oracle at f=1 and f=5, the noisy oracle at
# q = 0.25, 0.5 and 1.0 and random hints. The sweep runs every env and method's first seed
# before any second one, so a stopped grid is a complete screen of fewer seeds.
#   rl-trainer sweep configs/hint_use_grid.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use_grid
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1, 2]
history: 4
plot: false
hint_quality: false
hint_use: prior
# --prior-decay counted hinted steps when these runs were made (frames is the default now)
prior_decay_unit: hinted
prior_decay: 0.1
envs:
  BabyAI-OpenDoor-v0: {frames: 100_000, eval_every: 0}
  BabyAI-PickupLoc-v0: {frames: 100_000, eval_every: 0}
methods:
  - {name: baseline, hints: none, hint_use: observation}
  - {name: oracle f=1 prior d=0.1, hints: oracle, hint_every: 1}
  - {name: oracle f=5 prior d=0.1, hints: oracle, hint_every: 5}
  - {name: noisy q=0.25 prior d=0.1, hints: noisy, noise: 0.25, hint_every: 1}
  - {name: noisy q=0.5 prior d=0.1, hints: noisy, noise: 0.5, hint_every: 1}
  - {name: noisy q=1.0 prior d=0.1, hints: noisy, noise: 1.0, hint_every: 1}
  - {name: random prior d=0.1, hints: random, hint_every: 1}
