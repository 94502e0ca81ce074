#!/usr/bin/env bash
# Run CMD beside N "hosts": network namespaces joined by a bridge, with no route out of this
# machine, for tests of what crosses a network (DDS discovery between hosts).
#
#   launch_scripts/hosts.sh N CMD [ARGS...]
#
# Host K (1..N) is a network namespace with `lo` and `eth0`, 10.77.0.K/24, on bridge br0 of a
# fresh loopback-only namespace made by launch_scripts/netns.sh (nothing in it reaches a real
# network: no physical interface, no route but 10.77.0.0/24). KOHONAV_HOSTS_MULTICAST=0
# leaves eth0 without multicast (unicast discovery only); by default it has multicast and the
# route 224.0.0.0/4. CMD runs in the bridge's namespace and sees KOHONAV_HOST_PIDS, one pid
# per host: `nsenter -t PID -n PROGRAM` runs PROGRAM on that host. The hosts go when CMD ends.
set -euo pipefail

die() {
    echo "hosts.sh: error: $*" >&2
    exit 1
}

[[ $# -ge 2 ]] || { echo "usage: $0 N CMD [ARGS...]" >&2; exit 2; }
n=$1
shift
[[ "$n" =~ ^[1-9][0-9]?$ ]] || die "N must be 1..99, not '$n'"

here="$(dirname "$(realpath "${BASH_SOURCE[0]}")")"
if [[ "${_KOHONAV_HOSTS_INIT:-}" != 1 ]]; then
    # A fresh namespace of its own (not the caller's), so the bridge is this run's alone.
    _KOHONAV_HOSTS_INIT=1 exec env -u KOHONAV_NETNS "$here/netns.sh" "$(realpath "$0")" "$n" "$@"
fi
unset _KOHONAV_HOSTS_INIT
command -v nsenter > /dev/null || die "nsenter not found (util-linux)"

pids=()
cleanup() {
    [[ ${#pids[@]} -eq 0 ]] || kill "${pids[@]}" 2> /dev/null || true
}
trap cleanup EXIT

ip link add br0 type bridge
ip link set br0 up
for ((k = 1; k <= n; k++)); do
    # The host: a namespace held open by a process that waits until it is killed.
    unshare --net sleep infinity &
    pid=$!
    pids+=("$pid")
    # unshare has made the namespace once /proc/PID/ns/net differs from ours.
    for _ in $(seq 100); do
        [[ "$(readlink "/proc/$pid/ns/net")" != "$(readlink /proc/self/ns/net)" ]] && break
        sleep 0.02
    done
    ip link add "h$k" type veth peer name "e$k"
    ip link set "h$k" master br0
    ip link set "h$k" up
    ip link set "e$k" netns "$pid"
    nsenter -t "$pid" -n sh -ec "
        ip link set lo up
        ip link set e$k name eth0
        ip addr add 10.77.0.$k/24 dev eth0
        ip link set eth0 up
        if [ '${KOHONAV_HOSTS_MULTICAST:-1}' = 0 ]; then
            ip link set eth0 multicast off
        else
            ip route add 224.0.0.0/4 dev eth0
        fi"
done
KOHONAV_HOST_PIDS="${pids[*]}" "$@"
