"""What an observer on the loopback sees: every UDP datagram on `lo` to a port of one DDS domain.

    lo_capture.py --domain D --out FILE

Opens a raw AF_PACKET socket bound to `lo` (root, or CAP_NET_RAW, in the test's network
namespace), prints `CAPTURING` on stdout once it is bound, and until SIGINT/SIGTERM appends the
UDP payload of every IPv4/IPv6 datagram whose destination port belongs to ROS domain D (the
RTPS well-known ports: kohonav_rt.discovery_port(D) and 249 more, so concurrent tests on other domains
are left out) to FILE, each as a 4-byte little-endian length and the payload. A datagram sent
on `lo` passes the socket twice (outgoing and incoming); both are kept. Then it prints one
RESULT line with the number of datagrams and payload bytes written.
"""

import argparse
import signal
import socket
import struct

import kohonav_rt as rt

ETH_P_ALL = 0x0003
ETH_HLEN = 14
UDP = 17
# Linux; the socket module does not name it.
SO_RCVBUFFORCE = 33


def udp_payload(frame):
    """(destination port, payload) of a UDP datagram in an Ethernet frame, else None."""
    if len(frame) < ETH_HLEN:
        return None
    ethertype = struct.unpack_from("!H", frame, 12)[0]
    ip = frame[ETH_HLEN:]
    if ethertype == 0x0800 and len(ip) >= 20:
        ihl = (ip[0] & 0x0F) * 4
        if ip[9] != UDP or len(ip) < ihl + 8:
            return None
        udp = ip[ihl:]
    elif ethertype == 0x86DD and len(ip) >= 48:
        # No extension headers in DDS traffic: the next header must be UDP itself.
        if ip[6] != UDP:
            return None
        udp = ip[40:]
    else:
        return None
    dport, length = struct.unpack_from("!HH", udp, 2)
    return dport, udp[8:length]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    rt.require_loopback_only()
    lo_port = rt.discovery_port(args.domain)
    hi_port = lo_port + 249

    stop = False

    def on_signal(_sig, _frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.bind(("lo", 0))
    # A lockstep run sends thousands of datagrams a second: a buffer past rmem_max (root may).
    s.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, 256 << 20)
    s.settimeout(0.1)
    print("CAPTURING", flush=True)
    datagrams = 0
    total = 0
    with open(args.out, "wb") as out:
        while not stop:
            try:
                frame = s.recv(1 << 17)
            except socket.timeout:
                continue
            except InterruptedError:
                continue
            got = udp_payload(frame)
            if got is None or not lo_port <= got[0] <= hi_port:
                continue
            payload = got[1]
            out.write(struct.pack("<I", len(payload)))
            out.write(payload)
            datagrams += 1
            total += len(payload)
    rt.emit({"datagrams": datagrams, "bytes": total, "ports": [lo_port, hi_port]})


if __name__ == "__main__":
    main()
