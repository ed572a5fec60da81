# Did the observation mode lose something? The committed observation rows of results/minigrid
# (configs/results_minigrid.yaml, commit 7509327), rerun on today's main with the same
# settings, frames and seeds, the evaluation off (those runs had none), and compared episode
# by episode with the committed episodes.csv (benchmarks/rerun_match.py). A run that no longer
# matches is bisected on one seed.
#   rl-trainer sweep configs/observation_rerun.yaml
#   rl-trainer compress results/observation_rerun --over-mb 0   # as committed
#   python benchmarks/rerun_match.py results/observation_rerun results/minigrid
out: results/observation_rerun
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
eval_every: 0
methods:
  - {name: oracle f=1, hints: oracle, hint_every: 1}
  - {name: baseline, hints: none}
  - {name: oracle f=5, hints: oracle, hint_every: 5}
  - {name: random, hints: random, hint_every: 1}
