# LLM hints (f=5) from the embedded model (Gemma 3 270M, 4-bit, on the CPU, through a local
# hint server the sweep starts) on the three Minigrid envs, 3 seeds. At about 4 hints/s on
# 2 cores this is the slowest method by far (some 410 hints asked per 2,048 frames), so it
# runs at a small budget of its own: 2,048 frames per run (configs/results_minigrid.yaml
# runs 50,000 and 100,000). Its figures say whether the hint path works end to end and how
# good the hints are (summary.json hint_quality), not how far the agent gets; for that,
# point --server at a GPU server.
#   rl-trainer sweep configs/results_llm.yaml
out: results/minigrid
algo: ppo
frames: 2048
n_envs: 8
processes: 1
seeds: [0, 1, 2]
envs: [BabyAI-GoToObj-v0, BabyAI-OpenDoor-v0, BabyAI-PickupLoc-v0]
history: 4
# The embedded model on 2 CPU cores beside two trainers needs more than the trainer's
# default 2.5 s for a reset's 8 prompts: at that deadline the first calls time out, the
# client's breaker rests the server, and a short run ends before it returns (measured
# 2026-12-17: 0.3% of steps hinted). Two trainers at once kept it late even at 10 s, so
# the runs go one at a time (the server then has a core of its own).
deadline_ms: 10000
plot: false
methods:
  - {name: llm f=5 embedded, hints: llm, hint_every: 5}
