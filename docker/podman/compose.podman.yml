# docker-compose.yml under podman, where Docker Hub is out of reach: the images build on the
# debootstrapped base and Redis is Debian's (both made by docker/podman/base.sh).
#
#   podman-compose -f docker-compose.yml -f docker/podman/compose.podman.yml up
services:
  redis:
    image: localhost/hintrl-redis:bookworm
  hint-server:
    build:
      args:
        PYTHON_IMAGE: localhost/hintrl-base:bookworm
  trainer:
    build:
      args:
        PYTHON_IMAGE: localhost/hintrl-base:bookworm
