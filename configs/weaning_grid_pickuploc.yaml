# The weaning grid on PickupLoc at 500,000 frames (the hints-that-teach targets: the best
# method ≥ 80% with the hints withheld at 500K, against the mission-aware baseline): the
# screen's best method (prior+kickstart on LLM4Teach's schedule) and the baseline, seed 0
# first; then its random control and the other seeds. The sweep resumes from checkpoints
# (every 50,000 frames).
# Ran from 2026-12-25 13:38Z at commit 3cf2f9d, two processes beside short checks; a 500,000-frame
# run took 12 (baseline) to 20 minutes of a core. Committed: the runs that finished.
#   rl-trainer sweep configs/weaning_grid_pickuploc.yaml
#   rl-trainer report results/weaning_grid_pickuploc
out: results/weaning_grid_pickuploc
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1, 2]
history: 4
plot: false
hint_quality: false
mission_tokens: true
hint_every: 5
checkpoint_every: 50_000
envs:
  BabyAI-PickupLoc-v0: {frames: 500_000}
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=5 prior+kickstart llm4teach, hints: oracle, hint_use: prior+kickstart, kickstart_preset: llm4teach}
  - {name: random f=5 prior+kickstart llm4teach, hints: random, hint_use: prior+kickstart, kickstart_preset: llm4teach}
