# The kohonav node stack of one training run: recorder, controller and simulator over DDS.
#
#   kohonav launch launch/train.launch.yaml domain:=D run_dir:=DIR [seed:=S] [policy:=P] ...
#   ros2 launch kohonav train.launch.yaml domain:=D run_dir:=DIR [seed:=S] ...   (colcon install)
#
# launch_scripts/train.sh, kill_demo.sh, the benchmark (kohonav_bench) and the system tests
# (tests/) all start the stack from this file. It is in ROS 2's YAML launch format (only keys
# that launch's arg/set_env and launch_ros's node parse): the real `ros2 launch` runs it with
# the same result (tests/tests/ros2_tools.rs), and `kohonav launch` (cli/src/launch/) reads it
# without ROS 2 and, unlike ros2 launch, refuses any key it does not know.
#
# Shared values: the simulator and the controller take the same `seed`. The simulator builds
# the world of `kohonav experiment --runs 1 --seed S` (RunSeeds::new(S, 0).world) and the
# controller's learner draws from the same run's policy seed, so a lockstep run with seed S
# moves exactly as that experiment. All three nodes join ROS domain `domain`, set for every
# node with ROS_DOMAIN_ID (our nodes read it when no --domain is given).
#
# How the nodes are configured: as `ros2 launch` configures ROS 2 nodes, through their
# `--ros-args` (docs/protocol.md, "Node options and --ros-args"). `kohonav launch` gives each
# node `--ros-args -r __node:=NAME [-r __ns:=/NS] -p name:=value ... [-r from:=to ...]`: `name`
# is the node's ROS name, `namespace` its namespace (and that of its topics), each `param:`
# entry a parameter, which the node reads as its option of that name (`max_steps` is
# `--max-steps`), each `remap:` entry ({from: robot/cmd_move, to: ...}) a topic remap. A
# parameter whose value is empty after substitution keeps the node's own default (stated once,
# in its --help): `kohonav launch` leaves it out, `ros2 launch` passes it as '' in its
# parameter file, and the nodes take an empty string as not given.
#
# The end: the simulator is `on_exit: shutdown`, the launch ends when it exits (after
# MISSION_COMPLETE, STUCK, --max-steps ...), when any node fails, or on Ctrl-C. The nodes still
# running then get a moment to stop by themselves (on a halting beacon the controller and the
# recorder do), and are then stopped in the reverse of the order below: SIGINT, after
# `sigterm_timeout` seconds SIGTERM, after `sigkill_timeout` more SIGKILL.
launch:
  - arg: {name: domain, description: "ROS domain id (0..=232) of every node"}
  - arg: {name: run_dir, description: "directory of the run: bag/, summaries, learner.state"}
  - arg: {name: seed, default: "1", description: "the run's seed, shared by simulator and controller"}
  - arg: {name: policy, default: "kohonen", description: "kohonen, kohonen-dither, kohonen-gate, kohonen-2d, lion, fixed or rules:FILE"}
  - arg: {name: reading, default: "", description: "the Kohonen learner's reading: corrected or spec (empty: the controller's default)"}
  - arg: {name: rate, default: "", description: "real time at this many Hz (empty: lockstep)"}
  - arg: {name: targets, default: "", description: "number of targets (empty: the world's default)"}
  - arg: {name: size, default: "", description: "side of the square torus (empty: the world's default)"}
  - arg: {name: max_steps, default: "", description: "stop after this many steps (empty: no limit)"}
  - arg: {name: stuck_steps, default: "", description: "STUCK after this many steps without a capture, 0: never (empty: the controller's default)"}
  - arg: {name: sensor_noise, default: "", description: "sigma=S,miss=P,swap=Q or off (empty: off)"}
  - arg: {name: namespace, default: "", description: "namespace of every node and topic (empty: none)"}
  - arg: {name: wait_for_subscribers, default: "", description: "simulator and controller wait (up to 10 s) for this many subscribers of their step topics before the first step (empty: no wait; train.sh passes 2, the other node and the recorder)"}

  - set_env: {name: ROS_DOMAIN_ID, value: $(var domain)}

  # Started first, so that its readers are there before the first step.
  - node:
      pkg: kohonav_recorder
      exec: kohonav_recorder
      name: recorder
      namespace: $(var namespace)
      sigterm_timeout: 20.0
      param:
        - {name: out, value: $(var run_dir)/bag}

  - node:
      pkg: kohonav_controller
      exec: kohonav_controller
      name: controller
      namespace: $(var namespace)
      sigterm_timeout: 10.0
      param:
        - {name: seed, value: $(var seed)}
        - {name: policy, value: $(var policy)}
        - {name: reading, value: $(var reading)}
        - {name: stuck_steps, value: $(var stuck_steps)}
        - {name: state, value: $(var run_dir)/learner.state}
        - {name: summary, value: $(var run_dir)/controller.json}
        - {name: wait_for_subscribers, value: $(var wait_for_subscribers)}

  - node:
      pkg: kohonav_simulator
      exec: kohonav_simulator
      name: simulator
      namespace: $(var namespace)
      on_exit: shutdown
      sigterm_timeout: 10.0
      param:
        - {name: seed, value: $(var seed)}
        - {name: rate, value: $(var rate)}
        - {name: targets, value: $(var targets)}
        - {name: size, value: $(var size)}
        - {name: max_steps, value: $(var max_steps)}
        - {name: sensor_noise, value: $(var sensor_noise)}
        - {name: summary, value: $(var run_dir)/simulator.json}
        - {name: wait_for_subscribers, value: $(var wait_for_subscribers)}
