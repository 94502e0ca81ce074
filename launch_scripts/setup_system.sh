#!/usr/bin/env bash
# The system libraries the build links against, installed if missing (Debian/Ubuntu, as root):
# OpenSSL's headers and pkg-config for the `openssl` crate under rustdds's DDS Security
# plugins. test.sh and train.sh call it before cargo; it does nothing when they are there.
set -euo pipefail
if pkg-config --exists openssl 2> /dev/null; then
    exit 0
fi
echo "setup_system: OpenSSL development files or pkg-config missing; installing libssl-dev pkg-config" >&2
if [[ "$(id -u)" != 0 ]] || ! command -v apt-get > /dev/null; then
    echo "setup_system: ERROR: cannot install them here (needs root and apt-get): install your system's OpenSSL development package and pkg-config" >&2
    exit 1
fi
DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libssl-dev pkg-config > /dev/null \
    || { apt-get update > /dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libssl-dev pkg-config > /dev/null; }
pkg-config --exists openssl || { echo "setup_system: ERROR: openssl still not found by pkg-config" >&2; exit 1; }
