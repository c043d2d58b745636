# ROS 2 parameters of the smart_beam nodes (namespace /smart_beam by default).
# Pass with: --ros-args --params-file config/smart_beam.yaml [-p name:=value ...]
#
# Generated from smart_beam/schema.py, where each parameter's meaning, unit and range are
# declared: change the schema, then `smart-beam schema --write
# config/smart_beam.yaml` (test_param_schema checks that this file is what it writes).
# Every parameter's description: `ros2 param describe`.
#
# One /** section for all the nodes: each node takes the parameters it declares and
# ignores the others (a name no smart_beam node declares is an error). Keep it that way:
# rcl applies `-p name:=value` like a /** entry, so a `-p` after --params-file wins over
# this section, but a node section (/**/plant:) in any file would win over every `-p`.
# The values are the defaults in the code, except use_sim_time and the two config files.
# Config paths: "" = the core's default file in this config/ directory; relative paths are
# tried against the working directory, then against this config/ directory.
/**:
  ros__parameters:
    # --- all nodes
    use_sim_time: true  # every node follows the plant's /clock

    # --- plant, controller, logger, live
    controller_config: controller.yaml  # the same file as the default ""

    # --- plant, controller, logger
    mode: realtime  # realtime | lockstep

    # --- plant, controller
    beam_config: beam.yaml  # the same file as the default ""
    sched_priority: 20      # dimensionless, [0, 98]

    # --- plant, logger
    plant_step: 0.0005  # s, [1e-06, 0.1]

    # --- plant
    real_time_factor: 1.0          # dimensionless, [0.01, 100]
    tick_period: 0.0               # s, [0, 1]
    max_catch_up: 0.1              # s, [0.0001, 10]
    catch_up: answered             # answered | held
    catch_up_wait: 0.002           # s, [1e-05, 1]
    max_lag: 1.0                   # s, [0.01, 3600]
    watchdog_periods: 8.0          # dimensionless, [1, 1e+06]
    sensor_noise_std: 0.0          # V, [0, inf)
    noise_seed: 0                  # integer, [0, inf)
    stiffness_scale: 1.0           # dimensionless, [0.1, 10]
    damping_scale: 1.0             # dimensionless, [0, 100]
    publish_state: false           # bool
    duration: 0.0                  # s, [0, inf)
    wait_for_controller: true      # bool
    wait_for_logger: true          # bool
    start_timeout: 60.0            # s, (0, inf)
    lockstep_timeout: 5.0          # s, (0, inf)
    lockstep_publish_period: 0.01  # s, [0, 1]
    excitation: none               # none | multisine | chirp
    excitation_amplitude: 20.0     # V, [0.001, 200]
    excitation_band_low: 5.0       # Hz, [0.001, 10000]
    excitation_band_high: 195.0    # Hz, [0.001, 10000]
    excitation_length: 20.0        # s, [0.001, 3600]
    excitation_seed: 0             # integer, [0, inf)
    excitation_start: 0.0          # s, [0, inf)
    disturbance_schedule: ""
    dac_bits: 0                    # integer, [0, 32]
    dac_range: 0.0                 # V, [0, 1000]
    amplifier_gain: 20.0           # V/V, (0, 10000]
    amplifier_range: 0.0           # V, [0, 10000]
    amplifier_slew_rate: 0.0       # V/us, [0, 1e+06]
    amplifier_bandwidth: 0.0       # Hz, [0, 1e+08]
    amplifier_current_limit: 0.0   # A, [0, 1000]
    computation_delay: 0.0         # dimensionless, [0, 1]
    actuator_pattern: ""           # "" | force | moment
    bond_efficiency: 1.0           # dimensionless, (0, 1]
    hum_amplitude: 0.0             # V, [0, 100]
    hum_frequency: 50.0            # Hz, [1, 1000]
    hum_phase: 0.0                 # rad, [-6.28319, 6.28319]
    sensor_noise_density: 0.0      # V/sqrt(Hz), [0, 1]
    anti_alias_order: 0            # integer, [0, 8]
    anti_alias_cutoff: 200.0       # Hz, (0, 100000]
    adc_bits: 0                    # integer, [0, 32]
    adc_range: 0.0                 # V, [0, 10000]

    # --- controller
    feedback: ""  # "" | observer | state
    law: ""

    # --- logger
    output_dir: out/ros_log
    flush_period: 0.5         # s, [0.01, 1]
    drain_timeout: 5.0        # s, [0, 600]
    bag_split_duration: 60.0  # s, [0, 86400]
    rotation_period: 3600.0   # s, [0, 1e+07]
    rotation_size: 0.0        # MB, [0, 1e+06]
    csv_tips: every_step      # every_step | control_instants
    write_figures: true       # bool

    # --- live
    port: 8765          # integer, [0, 65535]
    host: 127.0.0.1
    max_rate_hz: 200.0  # Hz, [1, 10000]
