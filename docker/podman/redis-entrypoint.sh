#!/bin/sh
# redis-server with protected mode off, as Docker Hub's image starts it without a config file.
set -e
if [ "$1" = "redis-server" ]; then
  shift
  exec redis-server --protected-mode no "$@"
fi
exec "$@"
