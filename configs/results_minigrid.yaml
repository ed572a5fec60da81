# The project's Minigrid results at a CPU budget (docs/results.md, issue 15): GoToObj, OpenDoor
# and PickupLoc × {baseline, +text, oracle f=1 and f=5, noisy q=0.25 and 0.5, random} × 3 seeds,
# and the robustness sweep's noise q=0.75 and 1.0 on GoToObj and PickupLoc (q=0 is the oracle
# f=1 run: a noise of 0 never changes a hint). Our defaults, not the thesis's settings
# (configs/thesis_*.yaml): the 7×7 egocentric view, SB3 PPO (8 envs × 128 steps). A budget
# per env: 50,000 frames on GoToObj (the baseline passes 90% at about 36,000), 100,000 on
# OpenDoor and PickupLoc. Measured on an idle 2-core machine: 945 unhinted and 690 oracle
# frames/s per process, so the 75 runs take about 75 minutes over 2 processes. The thesis
# ran 3M, 3M and 5M frames.
#   rl-trainer sweep configs/results_minigrid.yaml
#   rl-trainer report results/minigrid --markdown docs/results.md
out: results/minigrid
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1, 2]
envs:
  BabyAI-GoToObj-v0: {frames: 50_000}
  BabyAI-OpenDoor-v0: {frames: 100_000}
  BabyAI-PickupLoc-v0: {frames: 100_000}
history: 4
plot: false
methods:
  - {name: baseline, hints: none}
  - {name: baseline +text, hints: none, mission_tokens: true}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
  - {name: oracle f=5, hints: oracle, hint_every: 5}
  - {name: noisy q=0.25, hints: noisy, noise: 0.25, hint_every: 1}
  - {name: noisy q=0.5, hints: noisy, noise: 0.5, hint_every: 1}
  - {name: random, hints: random, hint_every: 1}
  # the robustness sweep's other noise levels, on two envs only
  - {name: noisy q=0.75, hints: noisy, noise: 0.75, hint_every: 1, envs: [BabyAI-GoToObj-v0, BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0, hints: noisy, noise: 1.0, hint_every: 1, envs: [BabyAI-GoToObj-v0, BabyAI-PickupLoc-v0]}
