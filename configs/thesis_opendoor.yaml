# The thesis's Minigrid experiment on BabyAI-OpenDoor-v0 (Tables 5.4-5.6) with its own settings,
# as its code (Vab-jain/master-thesis-codebase, minigrid-rl-llm/) ran them: the full grid
# (FullyObsWrapper; "+text" adds the mission), the hint as a learned 32-d embedding and availability as
# a 16-d one, torch-ac's PPO (32 envs x 256 steps, 4 epochs, batch 256, lr 1.0e-4, entropy
# 0.01, clip 0.2, GAE 0.95, no memory), a 1,000-episode window, LLM hints given with
# probability 0.5 (its main LLM configuration; 0.2 too), oracle hints always.
# Where this machine does not allow it:
# - the LLM: the thesis called Llama-3.3-70B through an API, one blocking call per step, no
#   cache. Unset, the server here is a local one on the embedded Gemma 3 270M (about 4 hints/s
#   on 2 CPU cores: days for 3,000,000 frames); name a GPU server (--server).
# - the budget: 3,000,000 frames per run is about an hour per oracle run per core here, so the
#   non-LLM runs fit a long night, not a session.
# - seeds: the thesis ran one seed (42); we keep it and add two, for intervals.
# Not reproduced, on purpose: its unparsable answer shown as an available 'done' (here it is
# the neutral hint, counted invalid), and its env silently switched to the oracle after failed
# retries (here a failed call is the neutral hint, counted).
#   rl-trainer sweep configs/thesis_opendoor.yaml
out: runs/thesis
algo: ppo
frames: 3_000_000
n_envs: 32
vec: dummy             # 32 worker processes only cost IPC on 2 cores
processes: 2
seeds: [42, 0, 1]
envs: [BabyAI-OpenDoor-v0]
observation: full
hint_input: embedding
ppo_steps: 256
learning_rate: 1.0e-4
ent_coef: 0.01
metrics_window: 1000
history: 4
deadline_ms: 2500
# server: http://hint-server:8000
methods:
  - {name: baseline, hints: none}
  - {name: baseline +text, hints: none, mission_tokens: true}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
  - {name: oracle f=5, hints: oracle, hint_every: 5}
  - {name: llm f=5 p=0.5, hints: llm, hint_every: 5, hint_probability: 0.5}
  - {name: llm f=5 p=0.5 +text, hints: llm, hint_every: 5, hint_probability: 0.5, mission_tokens: true}
  - {name: llm f=5 p=0.2, hints: llm, hint_every: 5, hint_probability: 0.2}
  - {name: llm f=10 p=0.5, hints: llm, hint_every: 10, hint_probability: 0.5}
