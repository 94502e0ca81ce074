"""A raw listener on a ROS domain's DDS discovery multicast: decodes every SPDP announcement
(RTPS DATA from the SPDP writer) it hears and reports each participant's GUID prefix and the
locators it announces. It opens no DDS participant of its own, so whatever it hears came
from the processes under test.

    spdp_listen.py --domain D [--until-participants N] [--linger S] [--timeout S]
                   [--cmds JSON] [--cmd-log DIR]

It binds the domain's discovery multicast port (kohonav_graph.discovery_port) on 0.0.0.0 with SO_REUSEADDR
(as DDS participants do) and joins 239.255.0.1 on the loopback interface, then prints `READY`
on stdout. With --cmds (a JSON list of argv lists) it then starts those processes itself
(stderr to DIR/<i>.log) and, once N participants have been heard, reads each process's bound
UDP sockets (/proc/PID/fd and /proc/net/udp) and stops them with SIGINT. It ends when every
started process has exited and S more seconds have passed, or at --timeout. One RESULT line:
    {"participants": {prefix: {"packets": n, "first_seen": s, "sources": [ip],
                               "locators": {"metatraffic_unicast": ["ip:port"], ...}}},
     "packets": n (SPDP announcements), "rtps_datagrams": n (any RTPS datagram),
     "children": [{"argv": [...], "status": code or -signal, "stopped": bool,
                                 "bound": ["ip:port", ...]}]}
"""

import argparse
import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import time

import kohonav_graph

SPDP_WRITER = bytes([0x00, 0x01, 0x00, 0xC2])
DATA = 0x15
PID_SENTINEL = 0x0001
LOCATOR_PIDS = {
    0x0031: "default_unicast",
    0x0048: "default_multicast",
    0x0032: "metatraffic_unicast",
    0x0033: "metatraffic_multicast",
}


def parameters(buf, little):
    """A PL_CDR parameter list: (pid, value) until the sentinel."""
    fmt = "<HH" if little else ">HH"
    i = 0
    while i + 4 <= len(buf):
        pid, length = struct.unpack_from(fmt, buf, i)
        i += 4
        if pid == PID_SENTINEL:
            return
        yield pid & 0x3FFF, buf[i : i + length]
        i += length


def list_end(buf, little):
    """The length of the parameter list at the start of `buf`, its sentinel included."""
    fmt = "<HH" if little else ">HH"
    i = 0
    while i + 4 <= len(buf):
        pid, length = struct.unpack_from(fmt, buf, i)
        i += 4
        if pid == PID_SENTINEL:
            break
        i += length
    return i


def locator(value, little):
    kind, port = struct.unpack_from("<iI" if little else ">iI", value, 0)
    addr = value[8:24]
    if kind == 1:  # LOCATOR_KIND_UDPv4: the address in the last four bytes
        return f"{socket.inet_ntoa(addr[12:])}:{port}"
    return f"kind{kind}:{addr.hex()}:{port}"


def spdp_data(packet):
    """(guid prefix hex, {kind: [locators]}) for each SPDP DATA with a payload in `packet`."""
    if len(packet) < 20 or packet[:4] != b"RTPS":
        return
    prefix = packet[8:20].hex()
    i = 20
    while i + 4 <= len(packet):
        sub_id, flags = packet[i], packet[i + 1]
        little = bool(flags & 0x01)
        (length,) = struct.unpack_from("<H" if little else ">H", packet, i + 2)
        body = packet[i + 4 : i + 4 + length] if length else packet[i + 4 :]
        i += 4 + length if length else len(packet)
        if sub_id != DATA or len(body) < 20 or body[8:12] != SPDP_WRITER:
            continue
        if not flags & 0x04:  # no serialized payload (e.g. a dispose)
            continue
        (to_qos,) = struct.unpack_from("<H" if little else ">H", body, 2)
        j = 4 + to_qos
        if flags & 0x02:  # inline QoS first: skip it
            j += list_end(body[j:], little)
        payload = body[j:]
        if len(payload) < 4:
            continue
        encapsulation = payload[:2]
        pl_little = encapsulation in (b"\x00\x03", b"\x00\x01")
        locators = {}
        for pid, value in parameters(payload[4:], pl_little):
            if pid in LOCATOR_PIDS and len(value) >= 24:
                locators.setdefault(LOCATOR_PIDS[pid], []).append(locator(value, pl_little))
        yield prefix, locators


def bound_udp(pid):
    """The local addresses of process `pid`'s UDP sockets, from this namespace's /proc/net/udp."""
    inodes = set()
    try:
        for fd in os.listdir(f"/proc/{pid}/fd"):
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    except OSError:
        return []
    out = []
    with open("/proc/net/udp") as f:
        next(f)
        for line in f:
            cols = line.split()
            if cols[9] in inodes:
                ip_hex, port_hex = cols[1].split(":")
                ip = socket.inet_ntoa(struct.pack("<I", int(ip_hex, 16)))
                out.append(f"{ip}:{int(port_hex, 16)}")
    return sorted(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--until-participants", type=int, default=0)
    ap.add_argument("--linger", type=float, default=0.5)
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument("--cmds", default="[]")
    ap.add_argument("--cmd-log", default=".")
    args = ap.parse_args()

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("0.0.0.0", kohonav_graph.discovery_port(args.domain)))
    mreq = socket.inet_aton("239.255.0.1") + socket.inet_aton("127.0.0.1")
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
    print("READY", flush=True)

    start = time.monotonic()
    children = []
    for k, argv in enumerate(json.loads(args.cmds)):
        log = open(os.path.join(args.cmd_log, f"{k}.log"), "wb")
        p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=log)
        children.append({"argv": argv, "proc": p, "status": None, "stopped": False, "bound": []})

    participants = {}
    packets = 0
    rtps = 0
    stopped = False
    all_exited_at = None
    while True:
        now = time.monotonic()
        if now - start > args.timeout:
            break
        for c in children:
            if c["status"] is None and c["proc"].poll() is not None:
                c["status"] = c["proc"].returncode
        if all(c["status"] is not None for c in children):
            all_exited_at = all_exited_at or now
            if now - all_exited_at >= args.linger:
                break
        if (
            not stopped
            and args.until_participants
            and len(participants) >= args.until_participants
        ):
            stopped = True
            for c in children:
                if c["status"] is None:
                    c["bound"] = bound_udp(c["proc"].pid)
                    c["stopped"] = True
                    c["proc"].send_signal(signal.SIGINT)
        ready, _, _ = select.select([sock], [], [], 0.02)
        if not ready:
            continue
        data, (src, _) = sock.recvfrom(65536)
        if data[:4] == b"RTPS":
            rtps += 1
        for prefix, locators in spdp_data(data):
            packets += 1
            p = participants.setdefault(
                prefix,
                {"packets": 0, "first_seen": round(time.monotonic() - start, 3), "sources": [],
                 "locators": {}},
            )
            p["packets"] += 1
            if src not in p["sources"]:
                p["sources"].append(src)
            for kind, locs in locators.items():
                known = p["locators"].setdefault(kind, [])
                known.extend(x for x in locs if x not in known)

    for c in children:
        if c["status"] is None:
            c["proc"].kill()
            c["status"] = c["proc"].wait()
        del c["proc"]
    print("RESULT " + json.dumps({"participants": participants, "packets": packets,
                                  "rtps_datagrams": rtps, "children": children}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
