# The thesis's Minigrid experiment grid, run with our defaults (the 7×7 egocentric view, one-hot
# hints, SB3 PPO with 8 envs x 128 steps, a 100-episode window; configs/thesis_opendoor.yaml has the
# thesis's own settings), on BabyAI-OpenDoor-v0 (Tables 5.4 and 5.5): PPO, 3 seeds,
# baseline, oracle hints at f=1 and f=5, LLM hints at f=5 and f=10, each with and without the
# mission as text. LLM hints come from the server named here (unset: a local one on the
# embedded model, which on a CPU is far too slow for 3_000_000 frames: point it at a GPU server).
#   rl-trainer sweep configs/ours_opendoor.yaml
out: runs/ours
algo: ppo
frames: 3_000_000
n_envs: 16
vec: subproc
processes: 3
seeds: [0, 1, 2]
envs: [BabyAI-OpenDoor-v0]
history: 4
deadline_ms: 1000
# server: http://hint-server:8000
methods:
  - {name: baseline, hints: none}
  - {name: baseline +text, hints: none, mission_tokens: true}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
  - {name: oracle f=1 +text, hints: oracle, hint_every: 1, mission_tokens: true}
  - {name: oracle f=5, hints: oracle, hint_every: 5}
  - {name: oracle f=5 +text, hints: oracle, hint_every: 5, mission_tokens: true}
  - {name: llm f=5, hints: llm, hint_every: 5}
  - {name: llm f=5 +text, hints: llm, hint_every: 5, mission_tokens: true}
  - {name: llm f=10, hints: llm, hint_every: 10}
  - {name: llm f=10 +text, hints: llm, hint_every: 10, mission_tokens: true}
