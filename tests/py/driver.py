"""A robot driver written against docs/protocol.md alone: an rclpy program with its own small
grid world that takes the place of the `simulator` node. The Rust controller (and recorder)
talk to it unchanged.

    driver.py [--seed 1] [--size 20] [--walls 5] [--targets 10] [--range 20]
              [--subscribers 1] [--max-steps 20000] [--stall 10] [--log FILE.json]
              [--namespace NS]

The world: a size x size torus (grid row 0 at the top), straight horizontal and vertical walls
of 3 to 6 cells, `--targets` targets on distinct free cells reachable from the start, and a
robot with one of eight headings. Three range sensors look along heading -45 deg (left),
heading (ahead) and heading +45 deg (right), clockwise from north: each reports the first wall
or target within `--range` cells and the number of free cells before it (0 = adjacent), or
EMPTY with a NaN distance. Moves: LEFT/RIGHT turn 45 deg in place; AHEAD advances one cell
(diagonally on a diagonal heading), captures a target there (the robot enters the cell) or,
into a wall, is a collision (the robot stays).

The step protocol in lockstep: step k publishes Outcome{k-1} (not for k = 0), then the three
SensorReading{k} and the pose, and waits for Move{k}. Stale moves (step < k) are dropped and
counted, moves more than 1000 steps ahead or with a bad code are dropped with a warning. The
map (nav_msgs/OccupancyGrid, 100 = wall) and the targets (geometry_msgs/PoseArray) are
latched; the targets are published again after every capture.

It starts once /robot/cmd_move has a publisher and each sensor topic has `--subscribers`
subscribers. It stops on a beacon: MISSION_COMPLETE (exit 0, expected right after the outcome
that reports 0 targets left), STUCK / OPERATOR_HALT / FAULT (exit 2); after --max-steps
(exit 4); or when no move has come for --stall seconds (exit 5). It prints one RESULT line
(steps, captures, timings, dropped messages) and with --log writes every message it published
and every move it executed to FILE.json.
"""

import argparse
import collections
import json
import math
import random
import sys
import time

import rclpy
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from kohonav_msgs.msg import Beacon, Move, Outcome, SensorReading
from nav_msgs.msg import MapMetaData, OccupancyGrid
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header

import kohonav_rt as rt

FREE, WALL, TARGET = 0, 1, 2
# Clockwise from north; grid y grows downwards (north is dy = -1).
DELTAS = [(0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1)]


class GridWorld:
    """The driver's own world model (no kohonav code)."""

    def __init__(self, size, n_walls, n_targets, sensor_range, seed):
        self.w = self.h = size
        self.range = sensor_range
        rng = random.Random(seed)
        for _attempt in range(1000):
            cells = [FREE] * (size * size)
            for _ in range(n_walls):
                x, y = rng.randrange(size), rng.randrange(size)
                dx, dy = rng.choice([(1, 0), (0, 1)])
                for k in range(rng.randint(3, 6)):
                    cells[self.idx(x + dx * k, y + dy * k)] = WALL
            free = [i for i, c in enumerate(cells) if c == FREE]
            start = rng.choice(free)
            self.cells = cells
            reach = [i for i in self.reachable(start) if i != start]
            if len(reach) < n_targets:
                continue
            for i in rng.sample(sorted(reach), n_targets):
                cells[i] = TARGET
            self.x, self.y = start % size, start // size
            self.heading = rng.randrange(8)
            self.remaining = n_targets
            self.targets = n_targets
            return
        raise SystemExit("driver.py: no world layout with enough reachable cells")

    def idx(self, x, y):
        return (y % self.h) * self.w + (x % self.w)

    def reachable(self, start):
        seen, queue, out = {start}, collections.deque([start]), []
        while queue:
            i = queue.popleft()
            out.append(i)
            x, y = i % self.w, i // self.w
            for dx, dy in DELTAS:
                j = self.idx(x + dx, y + dy)
                if j not in seen and self.cells[j] != WALL:
                    seen.add(j)
                    queue.append(j)
        return out

    def look(self, heading):
        dx, dy = DELTAS[heading % 8]
        for k in range(1, self.range + 1):
            c = self.cells[self.idx(self.x + dx * k, self.y + dy * k)]
            if c == WALL:
                return SensorReading.WALL, float(k - 1)
            if c == TARGET:
                return SensorReading.TARGET, float(k - 1)
        return SensorReading.EMPTY, math.nan

    def sense(self):
        """(kind, distance) for left (heading -45 deg), ahead, right (+45 deg)."""
        return [self.look(self.heading - 1), self.look(self.heading), self.look(self.heading + 1)]

    def apply(self, move):
        if move == Move.LEFT:
            self.heading = (self.heading - 1) % 8
            return Outcome.NOTHING
        if move == Move.RIGHT:
            self.heading = (self.heading + 1) % 8
            return Outcome.NOTHING
        dx, dy = DELTAS[self.heading]
        i = self.idx(self.x + dx, self.y + dy)
        if self.cells[i] == WALL:
            return Outcome.COLLISION
        self.x, self.y = (self.x + dx) % self.w, (self.y + dy) % self.h
        if self.cells[i] == TARGET:
            self.cells[i] = FREE
            self.remaining -= 1
            return Outcome.CAPTURE
        return Outcome.NOTHING

    # --- map-frame views (docs/protocol.md, "Frames") ---

    def cell_centre(self, x, y):
        return x + 0.5, (self.h - 1 - y) + 0.5

    def yaw(self):
        return math.pi / 2 - self.heading * math.pi / 4

    def occupancy(self):
        data = [0] * (self.w * self.h)
        for y in range(self.h):
            for x in range(self.w):
                if self.cells[self.idx(x, y)] == WALL:
                    data[x + (self.h - 1 - y) * self.w] = 100
        return data

    def target_cells(self):
        return [(i % self.w, i // self.w) for i, c in enumerate(self.cells) if c == TARGET]


class Driver:
    def __init__(self, node, world, ns):
        self.node = node
        self.world = world
        self.moves = {}
        self.stale = 0
        self.bad = 0
        self.beacon = None
        self.step = 0
        self.log = {"readings": [], "outcomes": [], "moves": [], "poses": 0, "targets_msgs": 0}
        q, latched = rt.step_qos(), rt.latched_qos()
        self.sensor_pubs = [node.create_publisher(SensorReading, rt.sensor_topic(f, ns), q) for f in rt.SENSOR_FRAMES]
        self.outcome_pub = node.create_publisher(Outcome, rt.topic("/robot/outcome", ns), q)
        self.pose_pub = node.create_publisher(PoseStamped, rt.topic("/robot/pose", ns), q)
        self.map_pub = node.create_publisher(OccupancyGrid, rt.topic("/world/map", ns), latched)
        self.targets_pub = node.create_publisher(PoseArray, rt.topic("/world/targets", ns), latched)
        node.create_subscription(Move, rt.topic("/robot/cmd_move", ns), self.on_move, q)
        node.create_subscription(Beacon, rt.topic("/robot/beacon", ns), self.on_beacon, latched)
        self.move_topic = rt.topic("/robot/cmd_move", ns)
        self.sensor_topics = [rt.sensor_topic(f, ns) for f in rt.SENSOR_FRAMES]

    def header(self, frame):
        return Header(stamp=rt.stamp_now(self.node), frame_id=frame)

    def on_move(self, m):
        if m.step < self.step:
            self.stale += 1
        elif m.step > self.step + 1000 or m.move not in (Move.LEFT, Move.AHEAD, Move.RIGHT):
            self.bad += 1
            if self.bad <= 5:
                rt.log(f"dropped a bad move: step {m.step}, move {m.move} (now at step {self.step})")
        else:
            self.moves.setdefault(m.step, m.move)

    def on_beacon(self, m):
        if self.beacon is None and m.reason in (Beacon.MISSION_COMPLETE, Beacon.STUCK,
                                                 Beacon.OPERATOR_HALT, Beacon.FAULT):
            self.beacon = m

    def ready(self, n_subscribers):
        return self.node.count_publishers(self.move_topic) >= 1 and all(
            self.node.count_subscribers(t) >= n_subscribers for t in self.sensor_topics
        )

    def publish_world(self):
        w = self.world
        info = MapMetaData(resolution=1.0, width=w.w, height=w.h)
        info.origin.orientation.w = 1.0
        self.map_pub.publish(OccupancyGrid(header=self.header("map"), info=info, data=w.occupancy()))
        self.publish_targets()

    def publish_targets(self):
        w = self.world
        poses = []
        for x, y in w.target_cells():
            p = Pose()
            p.position.x, p.position.y = w.cell_centre(x, y)
            p.orientation.w = 1.0
            poses.append(p)
        self.targets_pub.publish(PoseArray(header=self.header("map"), poses=poses))
        self.log["targets_msgs"] += 1

    def publish_step(self, k, last_result):
        w = self.world
        if k > 0:
            self.outcome_pub.publish(Outcome(header=self.header(""), step=k - 1, result=last_result,
                                             targets_remaining=w.remaining))
            self.log["outcomes"].append([k - 1, last_result, w.remaining])
        for frame, pub, (kind, dist) in zip(rt.SENSOR_FRAMES, self.sensor_pubs, w.sense()):
            pub.publish(SensorReading(header=self.header(frame), step=k, kind=kind, distance=dist,
                                      max_range=float(w.range)))
            self.log["readings"].append([k, frame, kind, None if math.isnan(dist) else dist])
        ps = PoseStamped(header=self.header("map"))
        ps.pose.position.x, ps.pose.position.y = w.cell_centre(w.x, w.y)
        ps.pose.orientation = rt.quaternion_from_yaw(w.yaw())
        self.pose_pub.publish(ps)
        self.log["poses"] += 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", type=int, default=20)
    ap.add_argument("--walls", type=int, default=5)
    ap.add_argument("--targets", type=int, default=10)
    ap.add_argument("--range", type=int, default=20)
    ap.add_argument("--subscribers", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=20000)
    ap.add_argument("--stall", type=float, default=10.0)
    ap.add_argument("--start-timeout", type=float, default=20.0)
    ap.add_argument("--log")
    ap.add_argument("--namespace", default="")
    args = ap.parse_args()

    world = GridWorld(args.size, args.walls, args.targets, args.range, args.seed)
    rt.init()
    node = rclpy.create_node("driver")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    d = Driver(node, world, args.namespace)
    d.publish_world()

    if not rt.spin_until(ex, lambda: d.ready(args.subscribers), args.start_timeout):
        rt.log("no controller appeared")
        rt.emit({"steps": 0, "exit": "no controller"})
        sys.exit(5)
    # Let the far side's readers finish matching our writers before the first sample.
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)

    t0 = time.monotonic()
    result, captures, collisions, code, why = None, 0, 0, None, None
    k = 0
    while True:
        d.step = k
        d.publish_step(k, result)
        if result == Outcome.CAPTURE:
            d.publish_targets()
        # Wait for Move{k} (or a beacon that ends the run).
        wait_start = time.monotonic()
        while k not in d.moves and d.beacon is None:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - wait_start > args.stall:
                break
        if d.beacon is not None:
            reason = d.beacon.reason
            code, why = (0, "mission_complete") if reason == Beacon.MISSION_COMPLETE else (2, f"beacon {reason}")
            break
        if k not in d.moves:
            code, why = 5, f"no move for step {k} within {args.stall} s"
            break
        mv = d.moves.pop(k)
        d.log["moves"].append([k, mv])
        result = world.apply(mv)
        captures += result == Outcome.CAPTURE
        collisions += result == Outcome.COLLISION
        k += 1
        if k >= args.max_steps:
            code, why = 4, f"max steps {args.max_steps} reached"
            break
        if world.remaining == 0:
            # Publish the final outcome (targets_remaining 0) and the last readings; the
            # controller answers with MISSION_COMPLETE.
            d.step = k
            d.publish_step(k, result)
            d.publish_targets()
            end = time.monotonic() + args.stall
            while d.beacon is None and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            if d.beacon is not None and d.beacon.reason == Beacon.MISSION_COMPLETE:
                code, why = 0, "mission_complete"
            elif d.beacon is not None:
                code, why = 2, f"beacon {d.beacon.reason}"
            else:
                code, why = 6, "targets all captured but no MISSION_COMPLETE beacon"
            break
    elapsed = time.monotonic() - t0
    # Keep our writers alive a moment so late readers (the recorder) get the last samples.
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    if args.log:
        with open(args.log, "w") as f:
            json.dump(d.log, f)
    rt.emit({
        "steps": k,
        "captures": captures,
        "collisions": collisions,
        "targets": world.targets,
        "targets_remaining": world.remaining,
        "elapsed_s": elapsed,
        "steps_per_s": k / elapsed if elapsed > 0 else 0.0,
        "stale_moves": d.stale,
        "bad_moves": d.bad,
        "beacon": None if d.beacon is None else {"reason": d.beacon.reason, "step": d.beacon.step,
                                                  "detail": d.beacon.detail},
        "exit": why,
        "published": {"readings": len(d.log["readings"]), "outcomes": len(d.log["outcomes"]),
                      "poses": d.log["poses"], "targets": d.log["targets_msgs"]},
    })
    node.destroy_node()
    rclpy.shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
