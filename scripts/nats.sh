#!/usr/bin/env bash
# The NATS tests need Debian's nats-server (they start real servers, single and clustered, with
# JetStream) and openssl (the TLS test makes its own certificate authority). Installs what is
# missing once; as root through apt-get.
set -euo pipefail
missing=()
if ! command -v nats-server >/dev/null 2>&1 && [ ! -x /usr/sbin/nats-server ]; then
  missing+=(nats-server)
fi
if ! command -v openssl >/dev/null 2>&1; then
  missing+=(openssl)
fi
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "nats: installing ${missing[*]} (once)" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
else
  echo "nats: error: the NATS tests need ${missing[*]}; install it" \
       "(sudo apt-get install ${missing[*]}) and run again" >&2
  exit 1
fi
