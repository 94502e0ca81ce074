"""The paper's fixed behaviour as an rclpy controller (docs/protocol.md, "The step protocol"):
toward a visible target, ahead first, then left, then right; otherwise a uniformly random
move. It does not learn. Used by the benchmark (`kohonav_bench dds`) to compare an rclpy
controller with the Rust one in the same lockstep loop.

    fixed_controller.py [--seed 1] [--max-steps N] [--idle 3] [--executor single|events]
                        [--timing] [--namespace NS]

Step k: once the three readings of step k and the outcome of step k-1 are in, publish
Move{step: k}. An outcome with targets_remaining == 0 is relayed as Beacon{MISSION_COMPLETE}.
Stops on a halting beacon (STUCK, OPERATOR_HALT, FAULT, or MISSION_COMPLETE), after
--max-steps moves, or when no reading has come for --idle seconds after the first one. Prints
one RESULT line: moves sent, first and last step, elapsed time between the first reading and
the last move, and steps/s over that time; with --timing also the medians of where a step's
time goes (driver's turn and transport, the inputs arriving, the controller's own work).
"""

import argparse
import random
import time

import rclpy
from kohonav_msgs.msg import Beacon, Move, Outcome, SensorReading
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Header

import kohonav_rt as rt

HALTS = (Beacon.MISSION_COMPLETE, Beacon.STUCK, Beacon.OPERATOR_HALT, Beacon.FAULT)


class FixedController:
    def __init__(self, node, seed, max_steps, ns, timing=False):
        self.node = node
        # --timing: per step, when its first and last input came and how long the publish took.
        self.timing = timing
        self.t_in_first = {}
        self.t_in_last = {}
        self.t_sent = {}
        self.t_publish = []
        self.rng = random.Random(seed)
        self.max_steps = max_steps
        self.pending = {}  # step -> [left, ahead, right]
        self.outcome_step = -1  # the newest outcome's step
        self.next_step = 0  # the step we answer next
        self.moves = 0
        self.first_step = None
        self.t_first = None
        self.t_last = None
        self.last_input = None
        self.done = None
        self.beacon_sent = False
        q, latched = rt.step_qos(), rt.latched_qos()
        for i, frame in enumerate(rt.SENSOR_FRAMES):
            node.create_subscription(
                SensorReading, rt.sensor_topic(frame, ns), lambda m, i=i: self.on_reading(i, m), q
            )
        node.create_subscription(Outcome, rt.topic("/robot/outcome", ns), self.on_outcome, q)
        node.create_subscription(Beacon, rt.topic("/robot/beacon", ns), self.on_beacon, latched)
        self.move_pub = node.create_publisher(Move, rt.topic("/robot/cmd_move", ns), q)
        self.beacon_pub = node.create_publisher(Beacon, rt.topic("/robot/beacon", ns), latched)

    def on_reading(self, i, m):
        self.last_input = time.monotonic()
        if self.timing:
            self.t_in_first.setdefault(m.step, self.last_input)
            self.t_in_last[m.step] = self.last_input
        if self.t_first is None:
            self.t_first = self.last_input
            self.first_step = m.step
            self.next_step = m.step
            self.outcome_step = m.step - 1
        if m.step < self.next_step:
            return  # stale
        slot = self.pending.setdefault(m.step, [None, None, None])
        slot[i] = m
        self.try_act()

    def on_outcome(self, m):
        self.last_input = time.monotonic()
        if self.timing:
            # The outcome of k-1 belongs to the inputs of step k.
            self.t_in_first.setdefault(m.step + 1, self.last_input)
            self.t_in_last[m.step + 1] = self.last_input
        if m.step > self.outcome_step:
            self.outcome_step = m.step
        if m.targets_remaining == 0 and not self.beacon_sent:
            self.beacon_sent = True
            self.beacon_pub.publish(
                Beacon(header=Header(stamp=rt.stamp_now(self.node)), step=m.step,
                       reason=Beacon.MISSION_COMPLETE, detail="every target captured")
            )
            self.done = "mission_complete"
        self.try_act()

    def on_beacon(self, m):
        if m.reason in HALTS and self.done is None:
            self.done = f"beacon {m.reason}"

    def try_act(self):
        k = self.next_step
        slot = self.pending.get(k)
        if self.done or slot is None or None in slot or self.outcome_step < k - 1:
            return
        del self.pending[k]
        left, ahead, right = slot
        if ahead.kind == SensorReading.TARGET:
            mv = Move.AHEAD
        elif left.kind == SensorReading.TARGET:
            mv = Move.LEFT
        elif right.kind == SensorReading.TARGET:
            mv = Move.RIGHT
        else:
            mv = self.rng.randrange(3)
        msg = Move(header=Header(stamp=rt.stamp_now(self.node)), step=k, move=mv)
        t = time.monotonic()
        self.move_pub.publish(msg)
        if self.timing:
            t2 = time.monotonic()
            self.t_publish.append(t2 - t)
            self.t_sent[k] = t2
        self.moves += 1
        self.next_step = k + 1
        self.t_last = time.monotonic()
        if self.max_steps and self.moves >= self.max_steps:
            self.done = "max_steps"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=0)
    ap.add_argument("--idle", type=float, default=3.0)
    ap.add_argument("--start-timeout", type=float, default=20.0)
    ap.add_argument("--executor", choices=["single", "events"], default="single")
    ap.add_argument("--namespace", default="")
    ap.add_argument("--timing", action="store_true", help="report where each step's time goes")
    args = ap.parse_args()

    rt.init()
    node = rclpy.create_node("controller")
    if args.executor == "events":
        from rclpy.experimental import EventsExecutor

        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(node)
    c = FixedController(node, args.seed, args.max_steps, args.namespace, args.timing)
    t0 = time.monotonic()
    while c.done is None:
        ex.spin_once(timeout_sec=0.1)
        now = time.monotonic()
        if c.last_input is None and now - t0 > args.start_timeout:
            c.done = "no readings"
        elif c.last_input is not None and now - c.last_input > args.idle:
            c.done = "idle"
    # Let the last move (and beacon) reach their readers.
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    elapsed = (c.t_last - c.t_first) if c.t_last is not None else 0.0
    timing = None
    if args.timing and c.t_sent:
        # Per step k (k >= 1): move k-1 sent -> first input of k (the driver's turn plus the
        # transport), first -> last input of k (the four messages coming in one by one through
        # the executor), last input -> move k sent (policy, message, publish()).
        steps = [k for k in sorted(c.t_sent) if k >= 1 and (k - 1) in c.t_sent and k in c.t_in_first]
        def med_us(xs):
            xs = sorted(xs)
            return round(1e6 * xs[len(xs) // 2], 1) if xs else None
        timing = {
            "steps": len(steps),
            "sent_to_first_input_us": med_us([c.t_in_first[k] - c.t_sent[k - 1] for k in steps]),
            "first_to_last_input_us": med_us([c.t_in_last[k] - c.t_in_first[k] for k in steps]),
            "last_input_to_sent_us": med_us([c.t_sent[k] - c.t_in_last[k] for k in steps]),
            "publish_call_us": med_us(c.t_publish),
            "step_us": med_us([c.t_sent[k] - c.t_sent[k - 1] for k in steps]),
        }
    rt.emit({
        "timing": timing,
        "moves": c.moves,
        "first_step": c.first_step,
        "last_step": c.next_step - 1,
        "elapsed_s": elapsed,
        "steps_per_s": (c.moves - 1) / elapsed if elapsed > 0 else 0.0,
        "stopped": c.done,
        "executor": args.executor,
    })
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
