# BlueROV2 Heavy: 8 T200 thrusters, all 6 DOF.
# Frame: ROS REP 103 base_link, FLU: x forward, y left (port), z up; moments about the centre
# of gravity, taken at the frame origin. Geometry: the public BlueROV2 layout (vectored
# horizontal thrusters at +-45 deg at (+-0.14, +-0.10) m; verticals at (+-0.12, +-0.22) m), rounded to 1 cm;
# measure your own vehicle for precise work.
/**:                                    # any node name (rename freely); "thrust_allocator:" or "/ns/name:" targets one node
  ros__parameters:
    method: wls                         # qp | wls | pseudoinverse | svd | walsh; default wls
    saturation: redistribute            # clip | scale | redistribute (pseudoinverse, svd, walsh); default redistribute
    svd_floor: 1.0e-9                   # svd: singular values below this x the largest count as 0; default 1e-9
    dofs: [surge, sway, heave, roll, pitch, yaw]
    body_frame: base_link               # frame_id of incoming wrenches ("" is accepted too)
    wrench_timeout: 0.5                 # s without a valid wrench before zero thrust; default 0.5
    publish_thruster_topics: false      # also thrusters/<name>/cmd_thrust (std_msgs/Float64, N, gz-sim); default false
    dof_priority:                       # larger = gives way last when saturated (qp, wls); default 1.0 each
      surge: 1.0
      sway: 1.0
      heave: 2.0
      roll: 2.0
      pitch: 2.0
      yaw: 1.0
    supply_voltage: 16.0                # V: where the T200 curves are evaluated until a battery_state message says otherwise; default 16.0
    # max_current: 60.0                 # A: budget for the total thruster current (battery/tether fuse); default 0.0 = off
    deadband: ignore                    # ignore | nullspace: a thrust inside a T200's dead band gives 0 N and the achieved wrench says so, or (nullspace) goes to 0 N with the others taking its part; default ignore
    battery_timeout: 5.0                # s: battery_state is stale after this long (the last good voltage stays in use); default 5.0
    voltage_filter: 2.0                 # s: low-pass time constant of the battery voltage; default 2.0
    thruster_names: [front_starboard, front_port, rear_starboard, rear_port, vertical_front_starboard, vertical_front_port, vertical_rear_starboard, vertical_rear_port]
    curves:
      t200:                             # Blue Robotics T200, measured at 10-20 V (data/t200/README.md: where the data come from)
        type: measured                  # tables of (pulse width, force, current) per supply voltage
        unit: us                        # PWM microseconds; neutral is the middle of the zero-force rows (1500 us)
        tables:                         # relative paths: against this file's directory
          v10: {voltage: 10.0, file: ../data/t200/t200_10V.csv}
          v12: {voltage: 12.0, file: ../data/t200/t200_12V.csv}
          v14: {voltage: 14.0, file: ../data/t200/t200_14V.csv}
          v16: {voltage: 16.0, file: ../data/t200/t200_16V.csv}
          v18: {voltage: 18.0, file: ../data/t200/t200_18V.csv}
          v20: {voltage: 20.0, file: ../data/t200/t200_20V.csv}
    thrusters:
      front_starboard:                 # horizontal, 45 deg, pushes forward-left
        position: [0.14, -0.10, 0.0]    # m, body frame (FLU), from the centre of gravity
        direction: [1.0, 1.0, 0.0]          # normalised on load
        weight: 1.0                     # diagonal of H (larger = used less); default 1.0
        curve: t200                     # curves.<name> block; "" (default) = command is the thrust in N
        enabled: true                   # false = faulted, gets 0 N; default true
        max_rate: 0.0                   # N/s, 0 (default) = no rate limit
      front_port:                      # horizontal, -45 deg, pushes forward-right
        position: [0.14, 0.10, 0.0]
        direction: [1.0, -1.0, 0.0]          # normalised on load
        weight: 1.0
        curve: t200
      rear_starboard:                  # horizontal, 135 deg, pushes back-left
        position: [-0.14, -0.10, 0.0]
        direction: [-1.0, 1.0, 0.0]          # normalised on load
        weight: 1.0
        curve: t200
      rear_port:                       # horizontal, -135 deg, pushes back-right
        position: [-0.14, 0.10, 0.0]
        direction: [-1.0, -1.0, 0.0]          # normalised on load
        weight: 1.0
        curve: t200
      vertical_front_starboard:        # vertical, pushes up
        position: [0.12, -0.22, 0.0]
        direction: [0.0, 0.0, 1.0]          # normalised on load
        weight: 1.0
        curve: t200
      vertical_front_port:             # vertical, pushes up
        position: [0.12, 0.22, 0.0]
        direction: [0.0, 0.0, 1.0]          # normalised on load
        weight: 1.0
        curve: t200
      vertical_rear_starboard:         # vertical, pushes up
        position: [-0.12, -0.22, 0.0]
        direction: [0.0, 0.0, 1.0]          # normalised on load
        weight: 1.0
        curve: t200
      vertical_rear_port:              # vertical, pushes up
        position: [-0.12, 0.22, 0.0]
        direction: [0.0, 0.0, 1.0]          # normalised on load
        weight: 1.0
        curve: t200
