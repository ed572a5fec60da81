# Issue 28's last question at a budget where it can be answered: the embedded model (the tuned
# adapter, models/minigrid-relative) served through the server's student, with the prior
# (docs/hint-use.md), against the baseline and the oracle at the same cadence. GoToObj at
# 100,000 frames, 3 seeds (the issue asks for 500,000; this 2-core machine, shared, had room
# for this). The LLM rows are one `rl-trainer train` per seed, each with a fresh local server
# (so that no seed starts with another's student or cache):
#   rl-trainer sweep configs/student_llm.yaml
#   for s in 0 1 2; do rl-trainer train --env BabyAI-GoToObj-v0 --algo ppo --n-envs 8 \
#     --frames 100000 --history 0 --hints llm --hint-every 5 --hint-use prior --student \
#     --adapter models/minigrid-relative --encoding relative --prompting zero_shot \
#     --abstraction primitive --withheld-eval-every 20000 --no-plot --out results/student_llm \
#     --seeds $s; done
# PickupLoc (stop 34): the same command with --env BabyAI-PickupLoc-v0 --prior-decay 0.1
# --prior-decay-unit hinted (the mode issue 26's grid ran, in the unit it then had), its 3 seeds side by side; its baseline and oracle are issue 26's
# (results/hint_use_grid: the baseline, and the oracle at f=5 with the same prior), the same
# PPO settings at 100,000 frames. Then the issue's 500,000 frames, 3 seeds side by side:
# --frames 500000 --withheld-eval-every 100000 --name "llm f=5 prior d=0.1 student 500K".
out: results/student_llm
# The prior as these runs were made, its head start kept (--prior-decay 0; docs/hint-use.md)
prior_decay: 0
algo: ppo
n_envs: 8
processes: 1
seeds: [0, 1, 2]
history: 0
plot: false
envs:
  BabyAI-GoToObj-v0: {frames: 100_000, eval_every: 20_000}
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=5 prior, hints: oracle, hint_every: 5, hint_use: prior}
