#!/usr/bin/env bash
# The images' base and Redis for podman where Docker Hub is out of reach: a Debian bookworm
# root filesystem made by debootstrap, imported with `podman import`, and Redis from Debian's
# redis-server on top of it (docs/deployment.md, "With podman").
#
#   bash docker/podman/base.sh        # as root; needs debootstrap, podman (apt-get install)
#
# docker/Dockerfile builds on it unchanged: compose.podman.yml passes it as PYTHON_IMAGE.
set -euo pipefail
cd "$(dirname "$0")"

BASE=localhost/hintrl-base:bookworm
REDIS=localhost/hintrl-redis:bookworm
SUITE=${SUITE:-bookworm}
MIRROR=${MIRROR:-http://deb.debian.org/debian}

if ! podman image exists "$BASE"; then
  root=$(mktemp -d)
  trap 'rm -rf "$root"' EXIT
  # python3 is 3.11 on bookworm, as the Dockerfile's default python:3.11 image; `python` and
  # `pip` are the names the Dockerfile calls.
  debootstrap --variant=minbase \
    --include=python3,python3-pip,python3-venv,python-is-python3,ca-certificates \
    "$SUITE" "$root" "$MIRROR"
  rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/*
  # Debian marks its Python as managed by apt; in an image pip owns it, as in python:3.11.
  rm -f "$root"/usr/lib/python3*/EXTERNALLY-MANAGED
  # The host's certificate bundle, so that pip trusts what the host trusts.
  cp /etc/ssl/certs/ca-certificates.crt "$root"/etc/ssl/certs/ca-certificates.crt
  # A CPU torch wheel the host has (the Dockerfile's extra index may be out of reach):
  # pip prefers it to PyPI's CUDA build of the same version.
  mkdir -p "$root"/opt/wheels
  if compgen -G "/opt/wheels/torch-*+cpu-*.whl" >/dev/null; then
    cp /opt/wheels/torch-*+cpu-*.whl "$root"/opt/wheels/
  fi
  tar -C "$root" -c . | podman import \
    --change 'CMD ["python3"]' \
    --change 'ENV PIP_CERT=/etc/ssl/certs/ca-certificates.crt' \
    --change 'ENV PIP_FIND_LINKS=/opt/wheels' \
    --change 'ENV PIP_RETRIES=1' \
    - "$BASE"
fi

podman image exists "$REDIS" || podman build -f redis.Containerfile -t "$REDIS" .
echo "ready: $BASE $REDIS"
