# BlueROV2 (standard): 6 T200 thrusters. Two verticals side by side give heave and roll; pitch is not controllable, so it is not in dofs.
# Frame: ROS REP 103 base_link, FLU: x forward, y left (port), z up; moments about the centre
# of gravity, taken at the frame origin. Geometry: the public BlueROV2 layout (vectored
# horizontal thrusters at +-45 deg at (+-0.14, +-0.10) m; verticals at (0, +-0.11) m), rounded to 1 cm;
# measure your own vehicle for precise work.
/**:                                    # any node name (rename freely); "thrust_allocator:" or "/ns/name:" targets one node
  ros__parameters:
    method: wls                         # qp | wls | pseudoinverse | svd | walsh; default wls
    saturation: redistribute            # clip | scale | redistribute (pseudoinverse, svd, walsh); default redistribute
    svd_floor: 1.0e-9                   # svd: singular values below this x the largest count as 0; default 1e-9
    dofs: [surge, sway, heave, roll, yaw]
    body_frame: base_link               # frame_id of incoming wrenches ("" is accepted too)
    wrench_timeout: 0.5                 # s without a valid wrench before zero thrust; default 0.5
    publish_thruster_topics: false      # also thrusters/<name>/cmd_thrust (std_msgs/Float64, N, gz-sim); default false
    dof_priority:                       # larger = gives way last when saturated (qp, wls); default 1.0 each
      surge: 1.0
      sway: 1.0
      heave: 2.0
      roll: 2.0
      yaw: 1.0
    thruster_names: [front_starboard, front_port, rear_starboard, rear_port, vertical_starboard, vertical_port]
    curves:
      t200:                             # Blue Robotics T200 at 16 V, thrust -> ESC pulse width
        type: table                     # monotone lookup, linear interpolation
        unit: us                        # PWM microseconds; 1500 us = stop
        deadband: 0.2                   # N: |thrust| below this commands 1500 us
        thrust:  [-40.0, -30.0, -20.0, -10.0, -2.0, 0.0, 2.0, 10.0, 20.0, 30.0, 40.0, 51.5]   # N
        command: [1100.0, 1160.0, 1240.0, 1330.0, 1430.0, 1500.0, 1570.0, 1660.0, 1740.0, 1800.0, 1850.0, 1900.0]   # us
    thrusters:
      front_starboard:                 # horizontal, 45 deg, pushes forward-left
        position: [0.14, -0.10, 0.0]    # m, body frame (FLU), from the centre of gravity
        direction: [1.0, 1.0, 0.0]          # normalised on load
        min_thrust: -40.0               # N (T200 reverse at 16 V)
        max_thrust: 51.5                # N (T200 forward at 16 V)
        weight: 1.0                     # diagonal of H (larger = used less); default 1.0
        curve: t200                     # curves.<name> block; "" (default) = command is the thrust in N
        enabled: true                   # false = faulted, gets 0 N; default true
        max_rate: 0.0                   # N/s, 0 (default) = no rate limit
      front_port:                      # horizontal, -45 deg, pushes forward-right
        position: [0.14, 0.10, 0.0]
        direction: [1.0, -1.0, 0.0]          # normalised on load
        min_thrust: -40.0               # N (T200 reverse at 16 V)
        max_thrust: 51.5                # N (T200 forward at 16 V)
        weight: 1.0
        curve: t200
      rear_starboard:                  # horizontal, 135 deg, pushes back-left
        position: [-0.14, -0.10, 0.0]
        direction: [-1.0, 1.0, 0.0]          # normalised on load
        min_thrust: -40.0               # N (T200 reverse at 16 V)
        max_thrust: 51.5                # N (T200 forward at 16 V)
        weight: 1.0
        curve: t200
      rear_port:                       # horizontal, -135 deg, pushes back-right
        position: [-0.14, 0.10, 0.0]
        direction: [-1.0, -1.0, 0.0]          # normalised on load
        min_thrust: -40.0               # N (T200 reverse at 16 V)
        max_thrust: 51.5                # N (T200 forward at 16 V)
        weight: 1.0
        curve: t200
      vertical_starboard:              # vertical, pushes up
        position: [0.0, -0.11, 0.0]
        direction: [0.0, 0.0, 1.0]          # normalised on load
        min_thrust: -40.0               # N (T200 reverse at 16 V)
        max_thrust: 51.5                # N (T200 forward at 16 V)
        weight: 1.0
        curve: t200
      vertical_port:                   # vertical, pushes up
        position: [0.0, 0.11, 0.0]
        direction: [0.0, 0.0, 1.0]          # normalised on load
        min_thrust: -40.0               # N (T200 reverse at 16 V)
        max_thrust: 51.5                # N (T200 forward at 16 V)
        weight: 1.0
        curve: t200
