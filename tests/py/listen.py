"""A passive rclpy observer of a running kohonav stack: decodes every contract topic with the
generated Python `kohonav_msgs` (and nav_msgs / geometry_msgs) and checks each message
against docs/protocol.md.

    listen.py [--steps 60] [--timeout 20] [--namespace NS]

It waits until it has seen `--steps` complete steps (three readings and, after the first, the
outcome of the step before), then prints one RESULT line: counts per topic, every contract
violation it found (`violations`, the first 50 of them), a sample of each message, and the map
and targets it got from the latched topics.

Checks per message: frame_id equals the topic's sensor; kind in {EMPTY, WALL, TARGET};
distance NaN exactly when EMPTY, otherwise finite, >= 0 and <= max_range; per topic the steps
go up by exactly one (a repeat of the same step is counted, not an error); an outcome's result in {NOTHING, CAPTURE, COLLISION},
targets_remaining >= -1 and dropping by one exactly on CAPTURE; a move's code in {LEFT,
AHEAD, RIGHT}. Across topics: what move `k` led to must be what readings `k` predict (a
CAPTURE only after AHEAD with a target adjacent ahead, a COLLISION only after AHEAD with a wall
adjacent ahead); in real-time mode a late move may also give NOTHING.
"""

import argparse
import math
import time

import rclpy
from geometry_msgs.msg import PoseArray, PoseStamped
from kohonav_msgs.msg import Beacon, Move, Outcome, SensorReading
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import SingleThreadedExecutor

import kohonav_rt as rt


class Listener:
    def __init__(self, node, ns):
        self.node = node
        self.violations = []
        self.move_gaps = 0
        self.n_violations = 0
        self.counts = {}
        self.readings = {}  # step -> {frame: msg}
        self.last_step = {}  # topic -> last step seen
        self.repeats = {}
        self.outcomes = {}  # step -> msg
        self.moves = {}  # step -> msg
        self.samples = {}
        self.map = None
        self.targets = None
        self.beacons = []
        self.poses = 0
        self.last_pose = None
        self.first_stamp = None
        self.t0 = time.monotonic()
        q, latched = rt.step_qos(), rt.latched_qos()
        for frame in rt.SENSOR_FRAMES:
            node.create_subscription(
                SensorReading,
                rt.sensor_topic(frame, ns),
                lambda m, f=frame: self.on_reading(f, m),
                q,
            )
        node.create_subscription(Outcome, rt.topic("/robot/outcome", ns), self.on_outcome, q)
        node.create_subscription(Move, rt.topic("/robot/cmd_move", ns), self.on_move, q)
        node.create_subscription(PoseStamped, rt.topic("/robot/pose", ns), self.on_pose, q)
        node.create_subscription(OccupancyGrid, rt.topic("/world/map", ns), self.on_map, latched)
        node.create_subscription(PoseArray, rt.topic("/world/targets", ns), self.on_targets, latched)
        node.create_subscription(Beacon, rt.topic("/robot/beacon", ns), self.on_beacon, latched)

    def bad(self, text):
        self.n_violations += 1
        if len(self.violations) < 50:
            self.violations.append(text)

    def count(self, what, msg):
        self.counts[what] = self.counts.get(what, 0) + 1
        self.samples.setdefault(what, str(msg)[:400])

    def sequence(self, what, step):
        last = self.last_step.get(what)
        if last is not None and step == last:
            # A lockstep driver may publish a step again when its move is late (the simulator's
            # --resend-after): a repeat, not a gap.
            self.repeats[what] = self.repeats.get(what, 0) + 1
            return
        if last is not None and step != last + 1:
            self.bad(f"{what}: step {step} after {last}")
        self.last_step[what] = step

    def on_reading(self, frame, m):
        what = f"sensors/{frame}"
        self.count(what, m)
        self.sequence(what, m.step)
        if m.header.frame_id != frame:
            self.bad(f"{what} step {m.step}: frame_id {m.header.frame_id!r}")
        if m.kind not in (SensorReading.EMPTY, SensorReading.WALL, SensorReading.TARGET):
            self.bad(f"{what} step {m.step}: kind {m.kind}")
        if not (math.isfinite(m.max_range) and m.max_range > 0):
            self.bad(f"{what} step {m.step}: max_range {m.max_range}")
        if m.kind == SensorReading.EMPTY:
            if not math.isnan(m.distance):
                self.bad(f"{what} step {m.step}: EMPTY with distance {m.distance}")
        elif not (math.isfinite(m.distance) and 0 <= m.distance <= m.max_range):
            self.bad(f"{what} step {m.step}: kind {m.kind} with distance {m.distance}")
        elif m.distance != int(m.distance):
            self.bad(f"{what} step {m.step}: distance {m.distance} is not a cell count")
        self.readings.setdefault(m.step, {})[frame] = m

    def on_outcome(self, m):
        self.count("outcome", m)
        prev = self.outcomes.get(m.step - 1)
        self.sequence("outcome", m.step)
        if m.result not in (Outcome.NOTHING, Outcome.CAPTURE, Outcome.COLLISION):
            self.bad(f"outcome step {m.step}: result {m.result}")
        if m.targets_remaining < -1:
            self.bad(f"outcome step {m.step}: targets_remaining {m.targets_remaining}")
        if prev is not None and prev.targets_remaining >= 0:
            want = prev.targets_remaining - (1 if m.result == Outcome.CAPTURE else 0)
            if m.targets_remaining != want:
                self.bad(
                    f"outcome step {m.step}: targets_remaining {m.targets_remaining} after "
                    f"{prev.targets_remaining} with result {m.result}"
                )
        self.outcomes[m.step] = m

    def on_move(self, m):
        self.count("cmd_move", m)
        # In real time the controller answers the newest step: when a step's readings come in
        # late (a reading of step k after one of k+1), it skips step k (a stale reading,
        # counted by the controller) and the robot stands still. So moves must rise, by one as
        # a rule; a skipped step is counted, not a violation.
        last = self.last_step.get("cmd_move")
        if last is not None and m.step > last + 1:
            self.move_gaps += 1
            self.last_step["cmd_move"] = m.step - 1
        self.sequence("cmd_move", m.step)
        if m.move not in (Move.LEFT, Move.AHEAD, Move.RIGHT):
            self.bad(f"cmd_move step {m.step}: move {m.move}")
        self.moves[m.step] = m

    def on_pose(self, m):
        self.count("pose", m)
        self.poses += 1
        self.last_pose = m
        if m.header.frame_id != "map":
            self.bad(f"pose: frame_id {m.header.frame_id!r}")
        yaw_deg = math.degrees(rt.yaw_of(m.pose.orientation))
        if abs(yaw_deg / 45.0 - round(yaw_deg / 45.0)) > 1e-3:
            self.bad(f"pose: yaw {yaw_deg} deg is not a multiple of 45")
        for v in (m.pose.position.x, m.pose.position.y):
            if abs((v - 0.5) - round(v - 0.5)) > 1e-6:
                self.bad(f"pose: position {v} is not a cell centre")

    def on_map(self, m):
        self.count("map", m)
        self.map = m

    def on_targets(self, m):
        self.count("targets", m)
        self.targets = m

    def on_beacon(self, m):
        self.count("beacon", m)
        self.beacons.append({"reason": m.reason, "step": m.step, "detail": m.detail})

    def complete_steps(self):
        return sorted(
            k
            for k, r in self.readings.items()
            if len(r) == 3 and (k == 0 or (k - 1) in self.outcomes or min(self.readings) == k)
        )

    def cross_check(self):
        """Outcome k against readings k and move k."""
        checked = 0
        for k, out in self.outcomes.items():
            mv, r = self.moves.get(k), self.readings.get(k, {})
            if mv is None or "ahead" not in r:
                continue
            checked += 1
            ahead = r["ahead"]
            adjacent = (not math.isnan(ahead.distance)) and ahead.distance == 0
            if mv.move == Move.AHEAD and adjacent and ahead.kind == SensorReading.TARGET:
                want = Outcome.CAPTURE
            elif mv.move == Move.AHEAD and adjacent and ahead.kind == SensorReading.WALL:
                want = Outcome.COLLISION
            else:
                want = Outcome.NOTHING
            # In real-time mode a move that came too late leaves the robot still: NOTHING.
            if out.result != want and out.result != Outcome.NOTHING:
                self.bad(
                    f"step {k}: move {mv.move} with ahead kind {ahead.kind} at {ahead.distance} "
                    f"gave result {out.result}, expected {want}"
                )
        return checked


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument("--namespace", default="")
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("listen_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    li = Listener(node, args.namespace)
    rt.spin_until(
        ex,
        lambda: len(li.complete_steps()) >= args.steps and li.map is not None and li.targets is not None,
        args.timeout,
    )
    # Let the moves and outcomes of the last steps come in.
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    checked = li.cross_check()
    grid = li.map
    result = {
        "counts": li.counts,
        "complete_steps": len(li.complete_steps()),
        "first_step": min(li.readings) if li.readings else None,
        "last_step": max(li.readings) if li.readings else None,
        "cross_checked": checked,
        "violations": li.violations,
        "n_violations": li.n_violations,
        "repeats": li.repeats,
        "move_gaps": li.move_gaps,
        "samples": li.samples,
        "beacons": li.beacons,
        "kinds_seen": sorted({m.kind for r in li.readings.values() for m in r.values()}),
        "results_seen": sorted({o.result for o in li.outcomes.values()}),
        "moves_seen": sorted({m.move for m in li.moves.values()}),
        "max_range": sorted({m.max_range for r in li.readings.values() for m in r.values()}),
        "map": None
        if grid is None
        else {
            "frame_id": grid.header.frame_id,
            "width": grid.info.width,
            "height": grid.info.height,
            "resolution": grid.info.resolution,
            "cells": len(grid.data),
            "values": sorted(set(int(v) for v in grid.data)),
        },
        "targets": None
        if li.targets is None
        else {"frame_id": li.targets.header.frame_id, "count": len(li.targets.poses)},
        "last_targets_remaining": max(li.outcomes.items())[1].targets_remaining if li.outcomes else None,
    }
    rt.emit(result)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
