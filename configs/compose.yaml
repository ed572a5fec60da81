# What each `trainer` replica of docker-compose.yml runs: PPO on GoToObj without hints and
# with hints from the shared hint server (the embedded model unless .env names another
# backend). With the embedded model on 2 CPU cores, expect 30 to 45 minutes; the `gpu`
# profile's vLLM server answers faster. Replicas run the same grid into their own folders
# under the `runs` volume and share the server's cache.
algo: ppo
frames: 20000
n_envs: 8
processes: 2
seeds: [0]
envs: [BabyAI-GoToObj-v0]
deadline_ms: 1000
methods:
  - {name: baseline, hints: none}
  - {name: llm f=5, hints: llm, hint_every: 5}
