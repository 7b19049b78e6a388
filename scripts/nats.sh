#!/usr/bin/env bash
# The NATS tests need Debian's nats-server (they start real servers, single and clustered, with
# JetStream). Installs it once when missing; as root through apt-get.
set -euo pipefail
if command -v nats-server >/dev/null 2>&1 || [ -x /usr/sbin/nats-server ]; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "nats: installing nats-server (once)" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nats-server >/dev/null
else
  echo "nats: error: the NATS tests need nats-server; install it" \
       "(sudo apt-get install nats-server) and run again" >&2
  exit 1
fi
