# Redis from Debian's redis-server (7.0 on bookworm), on the debootstrapped base, for where
# Docker Hub's redis image is out of reach (docker/podman/base.sh builds it).
FROM localhost/hintrl-base:bookworm
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends redis-server \
    && rm -rf /var/lib/apt/lists/*
# As Docker Hub's redis image does for a server started without a config file: protected
# mode off, since the other containers of the network are its clients (Debian's default
# refuses them, and the hint server would bypass its cache).
COPY redis-entrypoint.sh /usr/local/bin/redis-entrypoint.sh
ENTRYPOINT ["sh", "/usr/local/bin/redis-entrypoint.sh"]
EXPOSE 6379
CMD ["redis-server"]
