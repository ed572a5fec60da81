# Issue 26's full grid for the mode that earned it in the screen (the prior, docs/hint-use.md):
# PickupLoc at 200,000 frames (twice the committed grid's budget; the issue asks for 500,000,
# which would take this 2-core machine about 4 hours for the 21 runs) × 3 seeds, the baseline
# against the oracle at f=1 and f=5, the noisy oracle at q = 0.25, 0.5 and 1.0 and random
# hints; then OpenDoor at the committed grid's 100,000 frames, whose baseline and
# observation rows are results/minigrid's.
#   rl-trainer sweep configs/hint_use_grid.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use_grid
algo: ppo
n_envs: 8
processes: 1
seeds: [0, 1, 2]
history: 4
plot: false
hint_quality: false
hint_use: prior
envs:
  BabyAI-PickupLoc-v0: {frames: 200_000, withheld_eval_every: 50_000}
  BabyAI-OpenDoor-v0: {frames: 100_000, withheld_eval_every: 25_000}
methods:
  - {name: baseline, hints: none, hint_use: observation}
  - {name: oracle f=1 prior, hints: oracle, hint_every: 1}
  - {name: oracle f=5 prior, hints: oracle, hint_every: 5}
  - {name: noisy q=0.25 prior, hints: noisy, noise: 0.25, hint_every: 1}
  - {name: noisy q=0.5 prior, hints: noisy, noise: 0.5, hint_every: 1}
  - {name: noisy q=1.0 prior, hints: noisy, noise: 1.0, hint_every: 1}
  - {name: random prior, hints: random, hint_every: 1}
