# syntax=docker/dockerfile:1.7
# Two images from one file, sharing the layers below the code:
#   docker build -f docker/Dockerfile --target hint-server -t hintrl/hint-server .
#   docker build -f docker/Dockerfile --target trainer -t hintrl/trainer .
# Layers go from what changes least (Python, torch) to what changes most (our code), so a
# code change reinstalls nothing. Versions come from docker/constraints.txt.

ARG PYTHON_IMAGE=python:3.11.11-slim-bookworm

FROM ${PYTHON_IMAGE} AS base
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore \
    # The CPU build of torch: the default index would pull a multi-GB CUDA one.
    PIP_EXTRA_INDEX_URL=https://download.pytorch.org/whl/cpu \
    PIP_CONSTRAINT=/app/docker/constraints.txt
RUN groupadd --system --gid 10001 hintrl \
    && useradd --system --uid 10001 --gid hintrl --create-home --home-dir /home/hintrl hintrl
WORKDIR /app
COPY docker/constraints.txt docker/requirements.py docker/
# torch alone is most of each image; both images share this layer.
RUN pip install --no-cache-dir "torch==2.13.0"

FROM base AS hint-server
COPY pyproject.toml ./
RUN python docker/requirements.py server llm > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt
COPY README.md ./
COPY shared shared
COPY services services
COPY clients clients
RUN pip install --no-cache-dir --no-deps . \
    && mkdir -p /home/hintrl/.cache/hintrl/models \
    && chown -R hintrl:hintrl /home/hintrl
USER 10001:10001
EXPOSE 8000
# Inside a container the server must listen beyond loopback; the port stays unpublished
# unless compose (or -p) publishes it.
ENV HINT_HOST=0.0.0.0
HEALTHCHECK --interval=5s --timeout=3s --start-period=180s --retries=5 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2)"]
CMD ["hint-server"]

FROM base AS trainer
COPY pyproject.toml ./
RUN python docker/requirements.py trainer > /tmp/requirements.txt \
    && pip install --no-cache-dir -r /tmp/requirements.txt
COPY README.md ./
COPY shared shared
COPY services services
COPY clients clients
COPY configs configs
RUN pip install --no-cache-dir --no-deps . \
    && mkdir -p /runs \
    && chown hintrl:hintrl /runs
USER 10001:10001
VOLUME ["/runs"]
CMD ["rl-trainer", "sweep", "configs/compose.yaml", "--out", "/runs/local"]
