# The weaning screen: which way of taking the hints away leaves an agent that does the task
# itself. Mission-aware agents (--mission-tokens) on every run, the baseline included, since
# without the mission only the hint says which door or object (an agent cannot be judged
# with its hints withheld then). Every run is evaluated at 10 points on the same held-out
# levels (rl_trainer.algos.evaluation): hints withheld, sampling, is the headline.
# Seed 0 of every row first, in the order below (a 2-core machine shared with other work
# ran about six 100,000-frame runs an hour): PickupLoc's methods, then OpenDoor's.
# Ran 2026-12-24/25: seed 0 of PickupLoc's rows and OpenDoor's baseline at commit ff9afc0,
# the other 20 runs at 78b48e7 (the same training code; the run builder between them), two
# processes beside other work.
# Seed 2 of OpenDoor's baseline and best two methods, and a random control in LLM4Teach's
# mode, came after, from configs/weaning_grid.yaml into the same folder.
#   rl-trainer sweep configs/weaning_screen.yaml
#   rl-trainer report results/weaning_screen
out: results/weaning_screen
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1]
history: 4
plot: false
hint_quality: false
mission_tokens: true
hint_every: 5
envs:
  BabyAI-PickupLoc-v0: {frames: 100_000}
  BabyAI-OpenDoor-v0: {frames: 100_000}
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=5 prior+kickstart self, hints: oracle, hint_use: prior+kickstart, kickstart_teacher: self}
  - {name: oracle f=5 prior+kickstart, hints: oracle, hint_use: prior+kickstart}
  - {name: random f=5 prior+kickstart self, hints: random, hint_use: prior+kickstart, kickstart_teacher: self}
  - {name: oracle f=5 prior+kickstart llm4teach, hints: oracle, hint_use: prior+kickstart, kickstart_preset: llm4teach}
  - {name: oracle f=5 prior, hints: oracle, hint_use: prior}
  - {name: oracle f=5 prior withdraw 0.25-0.75, hints: oracle, hint_use: prior, hint_withdraw: "0.25:0.75"}
  # Dropout and the noisy oracle have a config of their own, on OpenDoor only (not yet run to
  # its end): configs/weaning_screen_noisy.yaml.
