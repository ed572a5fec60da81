# docker compose up                         Redis, the hint server (embedded model, CPU), one trainer
# docker compose up --scale trainer=3       three trainers sharing the server and its cache
# COMPOSE_PROFILES=gpu HINT_BACKEND=openai docker compose up
#                                           the same, with hints from vLLM on a GPU
# Settings: copy .env.example to .env. Results: the `runs` volume (docs/deployment.md).
name: hintrl

services:
  redis:
    image: redis:7.4.1-alpine
    command: ["redis-server", "--save", "", "--appendonly", "no", "--maxmemory", "1gb",
              "--maxmemory-policy", "allkeys-lru"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  hint-server:
    image: hintrl/hint-server:${HINTRL_VERSION:-dev}
    build:
      context: .
      dockerfile: docker/Dockerfile
      target: hint-server
    command: ["hint-server"]
    env_file:
      - path: .env
        required: false
    environment:
      # These win over .env: inside the network the server listens on every interface and
      # caches in the redis service.
      HINT_HOST: 0.0.0.0
      HINT_PORT: "8000"
      HINT_CACHE_URL: redis://redis:6379/0
      HINT_BACKEND: ${HINT_BACKEND:-transformers}
      HINT_OPENAI_BASE_URL: http://vllm:8000/v1
      HINT_OPENAI_CONSTRAINT: ${HINT_OPENAI_CONSTRAINT:-choice}
    ports:
      - "127.0.0.1:${HINTRL_PORT:-8000}:8000"
    volumes:
      - models:/home/hintrl/.cache/hintrl/models
    depends_on:
      redis:
        condition: service_healthy
      vllm:
        condition: service_healthy
        required: false
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2)"]
      interval: 5s
      timeout: 3s
      retries: 5
      # The first start converts the embedded GGUF (about a minute on 2 cores).
      start_period: 180s
    restart: unless-stopped

  trainer:
    image: hintrl/trainer:${HINTRL_VERSION:-dev}
    build:
      context: .
      dockerfile: docker/Dockerfile
      target: trainer
    # Each replica writes to its own folder and names itself to the server: the container's
    # host name differs per replica. ($$ leaves the variable to the container's shell.)
    command: ["sh", "-c", "exec rl-trainer sweep \"$$TRAINER_CONFIG\" --server \"$$HINT_SERVER_URL\" --out \"$$RUNS_DIR/$$HOSTNAME\" --client-id \"$$HOSTNAME\""]
    environment:
      TRAINER_CONFIG: ${TRAINER_CONFIG:-configs/compose.yaml}
      HINT_SERVER_URL: http://hint-server:8000
      RUNS_DIR: /runs
    volumes:
      - runs:/runs
    depends_on:
      hint-server:
        condition: service_healthy

  vllm:
    profiles: [gpu]
    image: vllm/vllm-openai:${VLLM_IMAGE_TAG:-v0.11.0}
    command: ["--model", "${VLLM_MODEL:-google/gemma-3-270m-it}", "--served-model-name", "${VLLM_MODEL:-google/gemma-3-270m-it}",
              "--enable-prefix-caching", "--gpu-memory-utilization", "${VLLM_GPU_MEMORY_UTILIZATION:-0.5}"]
    environment:
      HF_TOKEN: ${HF_TOKEN:-}
    volumes:
      - huggingface:/root/.cache/huggingface
    ipc: host
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]
    healthcheck:
      test: ["CMD", "python3", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=2)"]
      interval: 10s
      timeout: 5s
      retries: 10
      start_period: 600s

volumes:
  runs:
  models:
  huggingface:
