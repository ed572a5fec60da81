# The weaning screen: which way of taking the hints away leaves an agent that does the task
# itself. Mission-aware agents (--mission-tokens) on every run, the baseline included, since
# without the mission only the hint says which door or object (an agent cannot be judged
# with its hints withheld then). Every run is evaluated at 10 points on the same held-out
# levels (rl_trainer.algos.evaluation): hints withheld, sampling, is the headline.
# The oracle at f=5 against each method first; the noisy oracle (q = 0.5) and random hints,
# the control, for the methods the oracle rows rank best (configs/weaning_controls.yaml).
#   rl-trainer sweep configs/weaning_screen.yaml
#   python -m rl_trainer.reporting.weaning_report results/weaning_screen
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
  - {name: oracle f=5 prior, hints: oracle, hint_use: prior}
  - {name: oracle f=5 prior withdraw 0.25-0.75, hints: oracle, hint_use: prior, hint_withdraw: "0.25:0.75"}
  - {name: oracle f=5 prior dropout 0.5, hints: oracle, hint_use: prior, hint_probability: 0.5}
  - {name: oracle f=5 prior+kickstart, hints: oracle, hint_use: prior+kickstart}
  - {name: oracle f=5 prior+kickstart self, hints: oracle, hint_use: prior+kickstart, kickstart_teacher: self}
  - {name: oracle f=5 prior+kickstart llm4teach, hints: oracle, hint_use: prior+kickstart, kickstart_preset: llm4teach}
