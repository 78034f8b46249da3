# Default parameters of the three roller_rig nodes (ros__parameters format, used by
# launch/rig.launch.py, rig_bringup and direct mode alike). test_parameters.py checks
# that these equal the defaults the nodes declare.
/**/rig_sim:
  ros__parameters:
    vehicle: high_speed_train          # config/vehicles/ name or YAML file
    speed_kmh: 200.0                   # roller surface speed [km/h]; settable while running
    mode: lockstep                     # lockstep | realtime
    control_period_s: 0.001            # control exchange period [s]
    physics_substeps: 4                # physics sub-steps per control period
    excitation: startup_sinusoid       # 1 mm / 20 m, so the first look shows moving signals; none | config/excitation/ name | YAML file | {inline mapping}
    nonlinear_contact: true            # creep saturation + flange contact
    initial_wheelset_lateral_m: 0.0    # initial wheelset lateral disturbance [m]
    damper: railway_secondary_lateral  # model for the off-state fail-safe force
    driver_timeout_s: 0.05             # realtime: driver silence before the fail-safe [s]
    lockstep_timeout_s: 5.0            # lockstep: wall-clock wait for a force [s]
    startup_timeout_s: 60.0            # wall-clock wait for the other two nodes [s]
    realtime_factor: 1.0               # realtime: sim seconds per wall second
    realtime_max_catch_up: 10          # realtime: overdue periods caught up on, beyond: skipped
    realtime_priority: 50              # realtime: SCHED_FIFO priority, rig_sim confined to one CPU unless cpu_affinity is set (0: normal)
    max_steps: 0                       # stop after N steps (0: run until stopped)
    state_publish_every: 1             # /rig/state every N steps (0: never; none without subscribers)
    clock_publish_every: 1             # /clock every N steps
    sensors_subscribers: 2             # lockstep: wait for damper_ctrl + current_driver
    state_subscribers: 0               # lockstep: wait for this many /rig/state subscribers
    diagnostics_period_s: 1.0          # /diagnostics period [s, wall clock]
    run_id: 0                          # run identity on every message; 0: random at start
    paired_driver: ""                  # driver whose forces count; "": the sole one at start
    max_damper_force_n: 100000.0       # assumed: 3x the default set's largest force, 60 kN s/m at 0.5 m/s [N]
    max_displacement: 0.5              # assumed: 50x the ~10 mm flange clearance; divergence bound [m, rad]
    max_acceleration_mps2: 2000.0      # assumed: ~200 g, 16x the worst hunting seen (124 m/s^2) [m/s^2]
    recorders: 0                       # lockstep: recorders in the handshake
    recorder_max_lag_steps: 5          # below the loop writers' depth 10, so no step is lost (docs/recording.md)
    cpu_affinity: ""                   # CPUs of the process, taskset syntax ("0", "1-2"); "": any
    contract_version: 1                # read-only: the HIL contract version (docs/hil.md)

/**/damper_ctrl:
  ros__parameters:
    strategy: hybrid                   # skyhook | groundhook | hybrid | passive_off | passive_on | constant
    variant: on_off                    # on_off | continuous
    alpha: 0.2                         # hybrid weight (seed 000: 0.2)
    skyhook_damping_ns_per_m: 150000.0     # assumed: on_off uses only its ratio to groundhook's (equal: alpha alone sets the sign); continuous clips the demand at max_current_a [N·s/m]
    groundhook_damping_ns_per_m: 150000.0  # assumed: equal to skyhook's (see there) [N·s/m]
    constant_current_a: 0.0            # current of the constant mode [A]
    max_current_a: 1.5                 # [A]
    damper: railway_secondary_lateral  # model for the force-to-current inverse
    control_period_s: 0.001            # [s], as rig_sim
    estimator_cutoff_hz: 0.1           # velocity-estimator high-pass cut-off [Hz]
    n_dampers: 4                       # the vehicle's MR dampers: must equal rig_sim's (it logs the count)
    run_switch_silence_s: 1.0          # assumed: 5x the 200 ms lock-step re-send, so a live run is never dropped [s]
    max_step_ahead: 1000               # assumed: 1 s at 1 kHz, beyond any real gap between readings [steps]
    cpu_affinity: ""                   # CPUs of the process, taskset syntax; "": any

/**/current_driver:
  ros__parameters:
    damper: railway_secondary_lateral  # MR damper model
    mode: lockstep                     # lockstep | realtime, as rig_sim
    time_constant_s: 0.01              # coil time constant [s]
    max_current_a: 1.5                 # amplifier saturation [A]
    slew_rate_a_per_s: 150.0           # [A/s]
    watchdog_timeout_s: 0.02           # no command for this long -> 0 A [s]
    control_period_s: 0.001            # [s], as rig_sim
    damper_substeps: 0                 # 0: the damper file's default
    n_dampers: 4                       # the vehicle's MR dampers: must equal rig_sim's (it logs the count)
    run_switch_silence_s: 1.0          # assumed: 5x the 200 ms lock-step re-send, so a live run is never dropped [s]
    max_step_ahead: 1000               # assumed: 1 s at 1 kHz, beyond any real gap between readings [steps]
    cpu_affinity: ""                   # CPUs of the process, taskset syntax; "": any
