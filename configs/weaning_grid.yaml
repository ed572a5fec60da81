# The weaning screen's best two methods on OpenDoor at 3 seeds (the screen ran 2), with the
# random control in the best method's own mode (the screen's control was self-distillation's).
# The same settings and method names as configs/weaning_screen.yaml, into the same folder, so
# that seeds 0 and 1 are the screen's runs and only the new ones train. Mission-aware agents
# (--mission-tokens), the baseline included; every run evaluated at 10 points on the same
# held-out levels (hints withheld, sampling, is the headline).
# PickupLoc's 500,000-frame grid has its own config: configs/weaning_grid_pickuploc.yaml.
# Ran 2026-12-25 12:44-13:08Z at commit 32c1ce7 (the training code of the screen's runs), two
# processes beside short checks.
#   rl-trainer sweep configs/weaning_grid.yaml
#   rl-trainer report results/weaning_screen
out: results/weaning_screen
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1, 2]
history: 4
plot: false
hint_quality: false
mission_tokens: true
hint_every: 5
envs:
  BabyAI-OpenDoor-v0: {frames: 100_000}
methods:
  - {name: oracle f=5 prior+kickstart llm4teach, hints: oracle, hint_use: prior+kickstart, kickstart_preset: llm4teach}
  - {name: baseline, hints: none}
  - {name: random f=5 prior+kickstart llm4teach, hints: random, hint_use: prior+kickstart, kickstart_preset: llm4teach}
  - {name: oracle f=5 prior+kickstart, hints: oracle, hint_use: prior+kickstart}
