# Issue 26: the embedded LLM's hints with the prior (docs/hint-use.md): the tuned Gemma 3
# 270M (models/minigrid-relative, served merged by a local hint server the sweep starts) at
# f=5 on GoToObj, against the baseline at the same budget and seed. The budget is what one
# CPU core of the model answers in under half an hour on a shared machine (about 3 hints/s
# idle; at history 0 the same view under the same mission recurs, so about 127 model calls
# per 1,000 frames against 210 at history 4: BENCHMARKS.md); the hint quality is on, so the
# page can say what the hints were worth on the states the agent visited.
#   rl-trainer sweep configs/hint_use_llm.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use_llm
# The prior as these runs were made, its head start kept (--prior-decay 0; docs/hint-use.md)
prior_decay: 0
algo: ppo
n_envs: 8
processes: 1
seeds: [0, 1]
envs:
  BabyAI-GoToObj-v0: {frames: 8_192, eval_every: 1_638}
history: 0
deadline_ms: 10000
plot: false
adapter: models/minigrid-relative
encoding: relative
prompting: zero_shot
abstraction: primitive
methods:
  - {name: baseline, hints: none}
  - {name: llm f=5 tuned prior, hints: llm, hint_every: 5, hint_use: prior}
