//! `kohonav launch-file fleet --robots N`: the node graph of a fleet of N robots as a plain
//! launch file in ROS 2's YAML format, which `kohonav launch` and the real `ros2 launch` both
//! run (ROS 2's YAML launch has no loops, so a file for N robots is written, not computed by
//! the launcher).
//!
//! The graph: one recorder (`--robots N`, every robot's topics), N controllers (`/rK/controller`,
//! `--robot K`, each its own process and learner, its state and summary `rK.learner.state`,
//! `rK.controller.json` in the run directory) and one fleet simulator (`--robots N`, robot rK's
//! topics under `/rK/`, `on_exit: shutdown`), in that order; the same launch arguments as
//! launch/train.launch.yaml where a fleet has them (lockstep only: no `rate`; the robots'
//! namespaces are fixed: no `namespace`).

use std::fmt::Write;

use sim_world::MAX_ROBOTS;

/// The launch file of a fleet of `robots` robots (2 ..= [`MAX_ROBOTS`]; one robot is
/// launch/train.launch.yaml).
pub fn fleet_file(robots: u32) -> Result<String, String> {
    if !(2..=MAX_ROBOTS).contains(&robots) {
        return Err(format!(
            "--robots must be in 2..={MAX_ROBOTS}, got {robots} (one robot: launch/train.launch.yaml)"
        ));
    }
    let mut s = format!(
        "# A fleet of {robots} robots in one world: one recorder, {robots} controllers (/r1/controller ..
# /r{robots}/controller, each its own process and learner) and one fleet simulator, over DDS.
# Written by `kohonav launch-file fleet --robots {robots}`; do not edit (write it again).
#
#   kohonav launch FILE domain:=D run_dir:=DIR [seed:=S] [policy:=P] ...
#   ros2 launch FILE domain:=D run_dir:=DIR [seed:=S] ...
#
# As launch/train.launch.yaml, for a fleet: the simulator (`robots: {robots}`) serves robot rK's
# topics under /rK/ and the controller of robot K runs in namespace /rK with `robot: K`, so the
# run moves exactly as `kohonav run --robots {robots} --seed S`. The recorder records every
# robot's topics. The launch ends when the simulator exits: after MISSION_COMPLETE (the fleet has
# captured every target), --max-steps, a halting beacon on the fleet's /robot/beacon, or when
# every robot has halted. A halting beacon on /rK/robot/beacon (OPERATOR_HALT, STUCK) halts
# robot K alone: its controller exits, the robot stands still, the others go on.
launch:
  - arg: {{name: domain, description: \"ROS domain id (0..=232) of every node\"}}
  - arg: {{name: run_dir, description: \"directory of the run: bag/, summaries, learner states\"}}
  - arg: {{name: seed, default: \"1\", description: \"the run's seed, shared by the simulator and every controller\"}}
  - arg: {{name: policy, default: \"kohonen\", description: \"every robot's policy: kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed or rules:FILE\"}}
  - arg: {{name: reading, default: \"\", description: \"the Kohonen learner's reading: corrected or spec (empty: the controller's default)\"}}
  - arg: {{name: targets, default: \"\", description: \"number of targets (empty: the world's default)\"}}
  - arg: {{name: size, default: \"\", description: \"side of the square torus (empty: the world's default)\"}}
  - arg: {{name: max_steps, default: \"\", description: \"stop after this many world steps (empty: no limit)\"}}
  - arg: {{name: stuck_steps, default: \"\", description: \"a robot's STUCK after this many steps without a capture, 0: never (empty: the controller's default)\"}}
  - arg: {{name: sensor_noise, default: \"\", description: \"sigma=S,miss=P,swap=Q or off (empty: off)\"}}
  - arg: {{name: wait_for_subscribers, default: \"\", description: \"simulator and controllers wait (up to 10 s) for this many subscribers of each robot's step topics (empty: no wait; train.sh passes 2, the other node and the recorder)\"}}

  - set_env: {{name: ROS_DOMAIN_ID, value: $(var domain)}}

  # Started first, so that its readers are there before the first step.
  - node:
      pkg: kohonav_recorder
      exec: kohonav_recorder
      name: recorder
      sigterm_timeout: 20.0
      param:
        - {{name: out, value: $(var run_dir)/bag}}
        - {{name: robots, value: {robots}}}
"
    );
    for k in 1..=robots {
        write!(
            s,
            "
  - node:
      pkg: kohonav_controller
      exec: kohonav_controller
      name: controller
      namespace: /r{k}
      sigterm_timeout: 10.0
      param:
        - {{name: robot, value: {k}}}
        - {{name: seed, value: $(var seed)}}
        - {{name: policy, value: $(var policy)}}
        - {{name: reading, value: $(var reading)}}
        - {{name: stuck_steps, value: $(var stuck_steps)}}
        - {{name: state, value: $(var run_dir)/r{k}.learner.state}}
        - {{name: summary, value: $(var run_dir)/r{k}.controller.json}}
        - {{name: wait_for_subscribers, value: $(var wait_for_subscribers)}}
"
        )
        .expect("writing to a String");
    }
    write!(
        s,
        "
  - node:
      pkg: kohonav_simulator
      exec: kohonav_simulator
      name: simulator
      on_exit: shutdown
      sigterm_timeout: 10.0
      param:
        - {{name: robots, value: {robots}}}
        - {{name: seed, value: $(var seed)}}
        - {{name: targets, value: $(var targets)}}
        - {{name: size, value: $(var size)}}
        - {{name: max_steps, value: $(var max_steps)}}
        - {{name: sensor_noise, value: $(var sensor_noise)}}
        - {{name: summary, value: $(var run_dir)/simulator.json}}
        - {{name: wait_for_subscribers, value: $(var wait_for_subscribers)}}
"
    )
    .expect("writing to a String");
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launch::LaunchFile;

    #[test]
    fn the_fleet_file_plans_a_recorder_n_controllers_and_the_fleet_simulator() {
        let text = fleet_file(3).unwrap();
        let plan = LaunchFile::parse(&text)
            .unwrap()
            .plan(&[
                ("domain".into(), "42".into()),
                ("run_dir".into(), "/r".into()),
                ("seed".into(), "7".into()),
            ])
            .unwrap();
        let labels: Vec<String> = plan.nodes.iter().map(|n| n.label()).collect();
        assert_eq!(
            labels,
            [
                "recorder",
                "r1.controller",
                "r2.controller",
                "r3.controller",
                "simulator"
            ]
        );
        let c2 = plan.node("r2.controller").unwrap();
        assert_eq!(
            c2.argv(),
            [
                "--ros-args",
                "-r",
                "__node:=controller",
                "-r",
                "__ns:=/r2",
                "-p",
                "robot:=2",
                "-p",
                "seed:=7",
                "-p",
                "policy:=kohonen",
                "-p",
                "state:=/r/r2.learner.state",
                "-p",
                "summary:=/r/r2.controller.json"
            ]
        );
        let sim = plan.node("simulator").unwrap();
        assert!(sim.shutdown_on_exit);
        assert_eq!(
            sim.argv()[3..7],
            ["-p", "robots:=3", "-p", "seed:=7"],
            "{:?}",
            sim.argv()
        );
        let rec = plan.node("recorder").unwrap();
        assert!(rec.argv().contains(&"robots:=3".to_string()));
        // `controller` names them all; a label one.
        assert_eq!(plan.clone().only(&["controller"]).unwrap().nodes.len(), 3);
        assert_eq!(plan.only(&["r3.controller"]).unwrap().nodes.len(), 1);
    }

    #[test]
    fn one_robot_or_too_many_are_refused() {
        assert!(fleet_file(1).unwrap_err().contains("train.launch.yaml"));
        assert!(fleet_file(MAX_ROBOTS + 1).is_err());
        assert!(fleet_file(MAX_ROBOTS).is_ok());
    }
}
