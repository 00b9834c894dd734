#!/usr/bin/env python3
"""A faulty Ethernet link for the two-host test tier: a layer-2 forwarder between two
interfaces that drops, delays (with jitter), duplicates and reorders frames, or cuts the
link altogether (a partition), as a bad tether would.

It stands in for `tc qdisc ... netem`, which the test machine's kernel cannot run (no
sch_netem). tests/ros2/twohost.sh starts it in a third network namespace, "link", between
the topside and vehicle ends (ROV_LINK_IMPAIR=1):

    python3 impair_link.py IF_A IF_B --control FILE --stats FILE

Every frame received on IF_A is sent out of IF_B and the other way round (AF_PACKET raw
sockets; the MTU stays as the interfaces have it). The impairment is read from the control
file whenever it changes, as `key=value` words (missing keys are 0):

    loss=5            percent of frames dropped, each direction
    delay_ms=50       added one-way delay ...
    jitter_ms=20      ... plus a uniform -jitter..+jitter (so frames may overtake)
    dup=10            percent of frames sent twice
    reorder=25        percent of frames held back reorder_ms more than the rest
    reorder_ms=30
    partition=1       drop everything, both ways

The stats file is rewritten (atomically) every 100 ms: a JSON object with, per direction
("a_to_b", "b_to_a"), the frames received, sent, dropped, duplicated, held back and
blocked by a partition, and the control words in force ("control"). The tests read it to
prove the impairment happened.

Frames that the sending kernel left with a partial UDP checksum (veth's checksum
offload: PACKET_AUXDATA says TP_STATUS_CSUMNOTREADY) are sent on with the IPv4 UDP
checksum field set to 0, "no checksum" in RFC 768, since the receiver would otherwise drop
them as corrupt. Our code, the Python standard library only.
"""

import argparse
import heapq
import json
import os
import random
import select
import signal
import socket
import struct
import sys
import time

ETH_P_ALL = 0x0003
SOL_PACKET = 263
PACKET_AUXDATA = 8
PACKET_OUTGOING = 4
TP_STATUS_CSUMNOTREADY = 1 << 3
AUXDATA = struct.Struct("=IIIHHHH")
KEYS = ("loss", "delay_ms", "jitter_ms", "dup", "reorder", "reorder_ms", "partition")
COUNTERS = ("received", "sent", "dropped", "duplicated", "held_back", "blocked")


def parse_control(text):
    """`key=value` words -> dict of floats; an unknown key or a bad value is an error."""
    control = dict.fromkeys(KEYS, 0.0)
    for word in text.split():
        key, sep, value = word.partition("=")
        if not sep or key not in KEYS:
            raise ValueError(f"unknown control word {word!r} (keys: {', '.join(KEYS)})")
        control[key] = float(value)
    return control


def raw_socket(ifname):
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.setsockopt(SOL_PACKET, PACKET_AUXDATA, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 << 20)
    s.bind((ifname, 0))
    s.setblocking(False)
    return s


def fix_partial_checksum(frame, ancdata):
    """The frame to send: with the UDP checksum zeroed if the kernel left it partial."""
    status = 0
    for level, kind, data in ancdata:
        if level == SOL_PACKET and kind == PACKET_AUXDATA and len(data) >= AUXDATA.size:
            status = AUXDATA.unpack_from(data)[0]
    if not status & TP_STATUS_CSUMNOTREADY:
        return frame
    # Ethernet II, IPv4, UDP only (all that DDS sends here).
    if len(frame) < 14 + 20 + 8 or frame[12:14] != b"\x08\x00" or frame[23] != 17:
        return frame
    ihl = (frame[14] & 0x0F) * 4
    at = 14 + ihl + 6
    if len(frame) < at + 2:
        return frame
    b = bytearray(frame)
    b[at:at + 2] = b"\x00\x00"
    return bytes(b)


class Forwarder:
    def __init__(self, if_a, if_b, control_path, stats_path, seed):
        self.socks = {"a": raw_socket(if_a), "b": raw_socket(if_b)}
        self.control_path = control_path
        self.stats_path = stats_path
        self.control = dict.fromkeys(KEYS, 0.0)
        self.control_mtime = None
        self.stats = {d: dict.fromkeys(COUNTERS, 0) for d in ("a_to_b", "b_to_a")}
        self.queue = []  # (due, seq, out side, frame)
        self.seq = 0
        self.rng = random.Random(seed)

    def read_control(self):
        try:
            mtime = os.stat(self.control_path).st_mtime_ns
        except FileNotFoundError:
            return
        if mtime == self.control_mtime:
            return
        self.control_mtime = mtime
        with open(self.control_path, encoding="utf-8") as f:
            text = f.read()
        try:
            self.control = parse_control(text)
        except ValueError as e:
            print(f"impair_link.py: error: {self.control_path}: {e}; control unchanged",
                  file=sys.stderr)

    def write_stats(self):
        tmp = self.stats_path + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump({**self.stats, "control": self.control}, f)
        os.replace(tmp, self.stats_path)

    def on_frame(self, came_in, frame, now):
        out = "b" if came_in == "a" else "a"
        st = self.stats["a_to_b" if came_in == "a" else "b_to_a"]
        c = self.control
        st["received"] += 1
        if c["partition"]:
            st["blocked"] += 1
            return
        if self.rng.random() * 100.0 < c["loss"]:
            st["dropped"] += 1
            return
        copies = 1
        if self.rng.random() * 100.0 < c["dup"]:
            copies = 2
            st["duplicated"] += 1
        for _ in range(copies):
            delay = c["delay_ms"]
            if c["jitter_ms"]:
                delay += self.rng.uniform(-c["jitter_ms"], c["jitter_ms"])
            if self.rng.random() * 100.0 < c["reorder"]:
                delay += c["reorder_ms"]
                st["held_back"] += 1
            self.seq += 1
            heapq.heappush(self.queue, (now + max(delay, 0.0) / 1000.0, self.seq, out, frame))

    def send_due(self, now):
        while self.queue and self.queue[0][0] <= now:
            _, _, out, frame = heapq.heappop(self.queue)
            if self.control["partition"]:
                # Frames in flight when the link is cut are lost with it.
                self.stats["a_to_b" if out == "b" else "b_to_a"]["blocked"] += 1
                continue
            try:
                self.socks[out].send(frame)
                self.stats["a_to_b" if out == "b" else "b_to_a"]["sent"] += 1
            except (BlockingIOError, OSError):
                self.stats["a_to_b" if out == "b" else "b_to_a"]["dropped"] += 1

    def run(self):
        by_fd = {s.fileno(): side for side, s in self.socks.items()}
        next_control = next_stats = 0.0
        poller = select.poll()
        for fd in by_fd:
            poller.register(fd, select.POLLIN)
        while True:
            now = time.monotonic()
            if now >= next_control:
                self.read_control()
                next_control = now + 0.01
            if now >= next_stats:
                self.write_stats()
                next_stats = now + 0.1
            self.send_due(now)
            timeout = 10.0
            if self.queue:
                timeout = min(timeout, max(0.0, (self.queue[0][0] - now) * 1000.0))
            for fd, _ in poller.poll(timeout):
                side = by_fd[fd]
                sock = self.socks[side]
                for _ in range(64):
                    try:
                        frame, ancdata, _, addr = sock.recvmsg(65536, socket.CMSG_SPACE(AUXDATA.size))
                    except BlockingIOError:
                        break
                    if addr[2] == PACKET_OUTGOING:
                        continue  # our own transmission, seen by the tap
                    self.on_frame(side, fix_partial_checksum(frame, ancdata), time.monotonic())


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("if_a")
    ap.add_argument("if_b")
    ap.add_argument("--control", required=True, help="control file (key=value words)")
    ap.add_argument("--stats", required=True, help="stats file (JSON), rewritten every 100 ms")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    Forwarder(args.if_a, args.if_b, args.control, args.stats, args.seed).run()


if __name__ == "__main__":
    main()
