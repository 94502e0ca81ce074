#!/usr/bin/env bash
# Run a command in a fresh network namespace that has only loopback, so that
# DDS discovery and traffic (rclpy / Fast DDS, ros2-client / rustdds) cannot
# leave this machine.
#
#   launch_scripts/netns.sh CMD [ARGS...]
#
# The namespace gets `lo` up, multicast on `lo`, and the route 224.0.0.0/4 via
# `lo` (so multicast discovery works between processes inside it). With
# KOHONAV_NETNS_MULTICAST=0 it gets neither (a default Linux host's loopback: no
# MULTICAST flag, no multicast route), so that only unicast discovery works. CMD sees
# KOHONAV_NETNS=1, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and ROS_DISTRO=kilted.
# Called again from inside such a namespace (KOHONAV_NETNS=1 and no interface
# but lo), it runs CMD in that same namespace, so that processes started by CMD
# can still reach each other. Needs root (or CAP_SYS_ADMIN) for `unshare -n`,
# and iproute2's `ip`.
set -euo pipefail

die() {
    echo "netns.sh: error: $*" >&2
    exit 1
}

if [[ $# -eq 0 ]]; then
    echo "usage: $0 CMD [ARGS...]" >&2
    exit 2
fi

# Interfaces of *this process's* network namespace (/sys/class/net would show
# the namespace sysfs was mounted in, not ours).
interfaces() {
    awk -F: 'NR > 2 { gsub(/ /, "", $1); print $1 }' /proc/net/dev
}

only_loopback() {
    [[ "$(interfaces | grep -vx lo | wc -l)" -eq 0 ]]
}

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DISTRO=kilted

# Second stage: this script re-runs itself under `unshare --net`.
if [[ "${_KOHONAV_NETNS_INIT:-}" == 1 ]]; then
    unset _KOHONAV_NETNS_INIT
    only_loopback || die "not in a fresh network namespace; refusing to run"
    ip link set lo up
    if [[ "${KOHONAV_NETNS_MULTICAST:-1}" == 0 ]]; then
        ip link set lo multicast off
    else
        ip link set lo multicast on
        ip route add 224.0.0.0/4 dev lo
    fi
    export KOHONAV_NETNS=1
    exec "$@"
fi

if [[ "${KOHONAV_NETNS:-}" == 1 ]]; then
    if only_loopback; then
        exec "$@"
    fi
    echo "netns.sh: KOHONAV_NETNS=1 but this namespace has interfaces" \
        "$(interfaces | grep -vx lo | tr '\n' ' ')- making a fresh one" >&2
fi

command -v unshare > /dev/null || die "unshare not found (util-linux)"
command -v ip > /dev/null || die "ip not found (apt-get install iproute2)"

self="$(realpath "${BASH_SOURCE[0]}")"
_KOHONAV_NETNS_INIT=1 exec unshare --net -- "$self" "$@"
