# Adaptive hint scheduling (issue 13 §2; docs/scheduling.md): fixed f=1 and f=5 against the
# progress and uncertainty schedules, with the oracle and the noisy oracle (q=0.25), on
# GoToObj and PickupLoc, 3 seeds, at a budget that fits a shared 2-core machine. The
# policy's normalised entropy falls only to about 0.9 in 20,000 frames, so a fixed entropy
# threshold skips almost nothing (0.5: no hint skipped; 0.95: 73-99% of f=1's hints still
# asked, docs/scheduling.md); the budgeted variant asks for the most uncertain 40% of the
# due hints whatever the entropy's level.
#   rl-trainer sweep configs/scheduling.yaml && python -m rl_trainer.reporting.schedule_report results/scheduling
out: results/scheduling
algo: ppo
frames: 20000
n_envs: 8
processes: 2
hint_quality: false
noise: 0.25
seeds: [0, 1, 2]
envs: [BabyAI-GoToObj-v0, BabyAI-PickupLoc-v0]
methods:
  - {name: oracle fixed f=1, hints: oracle, hint_every: 1}
  - {name: oracle fixed f=5, hints: oracle, hint_every: 5}
  - {name: oracle progress 1-10, hints: oracle, schedule: progress, hint_every: 1, hint_every_max: 10}
  - {name: oracle uncertainty budget 0.4, hints: oracle, schedule: uncertainty, hint_every: 1, uncertainty_budget: 0.4}
  - {name: noisy fixed f=1, hints: noisy, hint_every: 1}
  - {name: noisy fixed f=5, hints: noisy, hint_every: 5}
  - {name: noisy progress 1-10, hints: noisy, schedule: progress, hint_every: 1, hint_every_max: 10}
  - {name: noisy uncertainty budget 0.4, hints: noisy, schedule: uncertainty, hint_every: 1, uncertainty_budget: 0.4}
