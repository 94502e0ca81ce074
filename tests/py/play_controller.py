"""rclpy plays the controller against the kohonav simulator (lockstep) for a few steps and
records what the simulator said before and after every move.

    play_controller.py [--steps 30] [--settle 0.12] [--timeout 30] [--halt] [--namespace NS]

Per step `k` (docs/protocol.md, "The step protocol"): wait for the three SensorReadings of
step k (and the Outcome of step k-1), let the simulator's pose settle (in lockstep the
simulator is idle while it waits for our move, so the last pose that arrived is the robot's
pose now), then publish Move{step: k}. The move: toward a visible target (ahead, then left,
then right, like the fixed behaviour), up to and into the first wall seen ahead once to see a
collision, and
otherwise the next entry of a fixed script, so every run exercises every move and result.

Also computes, for every step, the readings the robot should get according to the latched
map (walls: occupancy 100), the latest latched target list and the pose: a ray cast along the
three sensor headings (heading +45 deg, heading, heading -45 deg), counting free cells before
the first wall or target within max_range.

With --halt it publishes Beacon{OPERATOR_HALT} after the last step.

Prints one RESULT line: {"trace": [...one entry per step...], "map": {...}, "errors": [...]}.
The Rust test (tests/tests/rclpy_moves.rs) makes the assertions.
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

# The first moves, whatever the robot sees: both turns, both ways.
OPENING = [Move.LEFT, Move.RIGHT, Move.RIGHT, Move.LEFT]
SCRIPT = [Move.LEFT, Move.AHEAD, Move.AHEAD, Move.RIGHT, Move.AHEAD, Move.RIGHT, Move.RIGHT,
          Move.AHEAD, Move.LEFT, Move.AHEAD, Move.AHEAD, Move.LEFT]


def pose_tuple(p, grid):
    """(cell column, map row, yaw in whole degrees 0..359) of a PoseStamped."""
    ox = grid.info.origin.position.x if grid else 0.0
    oy = grid.info.origin.position.y if grid else 0.0
    yaw = math.degrees(rt.yaw_of(p.pose.orientation)) % 360.0
    return {
        "x": p.pose.position.x,
        "y": p.pose.position.y,
        "col": math.floor(p.pose.position.x - ox),
        "row": math.floor(p.pose.position.y - oy),
        "yaw": int(round(yaw)) % 360,
    }


def ray_cast(grid, targets, pose, yaw_deg, max_range):
    """(kind, distance) the sensor at `yaw_deg` should report, in map coordinates (y up)."""
    w, h = grid.info.width, grid.info.height
    dx = int(round(math.cos(math.radians(yaw_deg))))
    dy = int(round(math.sin(math.radians(yaw_deg))))
    for k in range(1, int(max_range) + 1):
        c, r = (pose["col"] + dx * k) % w, (pose["row"] + dy * k) % h
        if (c, r) in targets:
            return SensorReading.TARGET, float(k - 1)
        if grid.data[c + r * w] == 100:
            return SensorReading.WALL, float(k - 1)
    return SensorReading.EMPTY, None


class Player:
    def __init__(self, node, ns):
        self.node = node
        self.readings = {}
        self.outcomes = {}
        self.pose = None
        self.pose_count = 0
        self.grid = None
        self.targets = None
        self.targets_count = 0
        q, latched = rt.step_qos(), rt.latched_qos()
        for frame in rt.SENSOR_FRAMES:
            node.create_subscription(
                SensorReading,
                rt.sensor_topic(frame, ns),
                lambda m, f=frame: self.readings.setdefault(m.step, {}).__setitem__(f, m),
                q,
            )
        node.create_subscription(Outcome, rt.topic("/robot/outcome", ns), self.on_outcome, q)
        node.create_subscription(PoseStamped, rt.topic("/robot/pose", ns), self.on_pose, q)
        node.create_subscription(OccupancyGrid, rt.topic("/world/map", ns), self.on_map, latched)
        node.create_subscription(PoseArray, rt.topic("/world/targets", ns), self.on_targets, latched)
        self.move_pub = node.create_publisher(Move, rt.topic("/robot/cmd_move", ns), q)
        self.beacon_pub = node.create_publisher(Beacon, rt.topic("/robot/beacon", ns), latched)

    def on_outcome(self, m):
        self.outcomes[m.step] = m

    def on_pose(self, m):
        self.pose = m
        self.pose_count += 1

    def on_map(self, m):
        self.grid = m

    def on_targets(self, m):
        self.targets = m
        self.targets_count += 1

    def target_cells(self):
        if self.targets is None or self.grid is None:
            return set()
        ox, oy = self.grid.info.origin.position.x, self.grid.info.origin.position.y
        return {(math.floor(p.position.x - ox), math.floor(p.position.y - oy)) for p in self.targets.poses}


def choose(k, readings, collided):
    left, ahead, right = (readings[f] for f in rt.SENSOR_FRAMES)
    if k < len(OPENING):
        return OPENING[k]
    if ahead.kind == SensorReading.TARGET:
        return Move.AHEAD
    if ahead.kind == SensorReading.WALL and not collided:
        return Move.AHEAD  # walk up to the wall and into it, once
    if left.kind == SensorReading.TARGET:
        return Move.LEFT
    if right.kind == SensorReading.TARGET:
        return Move.RIGHT
    return SCRIPT[k % len(SCRIPT)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--settle", type=float, default=0.12, help="quiet time for the pose, s")
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--halt", action="store_true")
    ap.add_argument("--namespace", default="")
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("play_controller")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    pl = Player(node, args.namespace)
    deadline = time.monotonic() + args.timeout
    errors, trace = [], []
    collided = False

    def settle():
        """Spin until no pose has arrived for --settle seconds (at most 2 s)."""
        end = time.monotonic() + 2.0
        n, quiet_since = pl.pose_count, time.monotonic()
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
            if pl.pose_count != n:
                n, quiet_since = pl.pose_count, time.monotonic()
            elif time.monotonic() - quiet_since >= args.settle:
                return

    def snapshot():
        return None if pl.pose is None else pose_tuple(pl.pose, pl.grid)

    for k in range(args.steps):
        ready = rt.spin_until(
            ex,
            lambda: len(pl.readings.get(k, {})) == 3 and (k == 0 or (k - 1) in pl.outcomes),
            max(0.0, deadline - time.monotonic()),
            period=0.01,
        )
        if not ready:
            errors.append(f"timed out waiting for the readings of step {k} "
                          f"(have steps {sorted(pl.readings)[-3:]}, outcomes {sorted(pl.outcomes)[-3:]})")
            break
        settle()
        if k > 0:
            trace[-1]["outcome"] = {
                "result": pl.outcomes[k - 1].result,
                "targets_remaining": pl.outcomes[k - 1].targets_remaining,
            }
            trace[-1]["pose_after"] = snapshot()
        r = pl.readings[k]
        entry = {
            "step": k,
            "readings": [[r[f].kind, None if math.isnan(r[f].distance) else r[f].distance, r[f].header.frame_id]
                         for f in rt.SENSOR_FRAMES],
            "max_range": r["ahead"].max_range,
            "pose_before": snapshot(),
            "targets_listed": None if pl.targets is None else len(pl.targets.poses),
        }
        if pl.grid is not None and entry["pose_before"] is not None:
            cells = pl.target_cells()
            yaw = entry["pose_before"]["yaw"]
            entry["expected_readings"] = [
                list(ray_cast(pl.grid, cells, entry["pose_before"], yaw + off, r["ahead"].max_range))
                for off in (45, 0, -45)
            ]
        mv = choose(k, r, collided)
        if mv == Move.AHEAD and r["ahead"].kind == SensorReading.WALL and r["ahead"].distance == 0:
            collided = True
        entry["move"] = mv
        trace.append(entry)
        pl.move_pub.publish(Move(header=rt_header(node), step=k, move=mv))

    # The outcome and pose after the last move.
    if trace and not errors:
        k = args.steps
        ok = rt.spin_until(ex, lambda: (k - 1) in pl.outcomes and len(pl.readings.get(k, {})) == 3,
                           max(0.0, deadline - time.monotonic()), period=0.01)
        if ok:
            settle()
            trace[-1]["outcome"] = {
                "result": pl.outcomes[k - 1].result,
                "targets_remaining": pl.outcomes[k - 1].targets_remaining,
            }
            trace[-1]["pose_after"] = snapshot()
        else:
            errors.append(f"no outcome for the last step {k - 1}")

    if args.halt:
        pl.beacon_pub.publish(Beacon(header=rt_header(node), step=args.steps, reason=Beacon.OPERATOR_HALT,
                                     detail="play_controller.py: test over"))
        # Keep the (latched) beacon available until the simulator has it: spin a moment.
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)

    g = pl.grid
    rt.emit({
        "trace": trace,
        "errors": errors,
        "poses_received": pl.pose_count,
        "targets_messages": pl.targets_count,
        "map": None if g is None else {
            "frame_id": g.header.frame_id, "width": g.info.width, "height": g.info.height,
            "resolution": g.info.resolution,
            "origin": [g.info.origin.position.x, g.info.origin.position.y],
            "values": sorted(set(int(v) for v in g.data)),
        },
    })
    node.destroy_node()
    rclpy.shutdown()


def rt_header(node):
    from std_msgs.msg import Header

    return Header(stamp=rt.stamp_now(node), frame_id="")


if __name__ == "__main__":
    main()
