# The release experiment on a full ROS 2 install, as `smart-beam run` starts it:
#   ros2 launch smart_beam smart_beam.launch.yaml duration:=5.0 mode:=lockstep \
#       feedback:=state output_dir:=out/launch
# Each node reads config/smart_beam.yaml, then the arguments below. The plant exits after
# `duration` s of sim time and ends the launch: the logger then closes the run (CSV, bag,
# summary.json, figures). duration:=0.0 runs until Ctrl-C.
# The arguments are the run settings of smart_beam/schema.py (RUN_SETTINGS), with their
# defaults and descriptions: test_param_schema checks that they agree.
launch:
- arg:
    name: duration
    default: '5.0'
    description: sim time of the run, s
- arg:
    name: mode
    default: realtime
    description: 'realtime (sim time paced to wall time) or lockstep (the plant waits for each
      command: deterministic)'
- arg:
    name: feedback
    default: observer
    description: 'controller feedback: observer (estimate from the sensor voltage) or state
      (the 24 states from the plant)'
- arg:
    name: output_dir
    default: out/ros_launch
    description: the logger's directory for log.csv, bag/, summary.json and the figures

- node:
    pkg: smart_beam
    exec: logger
    name: logger
    namespace: /smart_beam
    param:
    - from: $(find-pkg-share smart_beam)/config/smart_beam.yaml
    - {name: mode, value: $(var mode)}
    - {name: output_dir, value: $(var output_dir)}

- node:
    pkg: smart_beam
    exec: controller
    name: controller
    namespace: /smart_beam
    param:
    - from: $(find-pkg-share smart_beam)/config/smart_beam.yaml
    - {name: mode, value: $(var mode)}
    - {name: feedback, value: $(var feedback)}

- node:
    pkg: smart_beam
    exec: plant
    name: plant
    namespace: /smart_beam
    on_exit: shutdown
    param:
    - from: $(find-pkg-share smart_beam)/config/smart_beam.yaml
    - {name: mode, value: $(var mode)}
    - {name: duration, value: $(var duration)}
    - {name: publish_state, value: $(equals $(var feedback) state)}
