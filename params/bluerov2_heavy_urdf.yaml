# BlueROV2 Heavy with the geometry from its URDF (urdf/bluerov2_heavy.urdf): the same vehicle
# as bluerov2_heavy.yaml, whose T it equals column for column. The URDF gives which joints are
# thrusters (its gz-sim Thruster plugins) and each one's position and axis in base_link;
# this file gives the curve (and with it the limits at the supply voltage), once for all eight thrusters in thruster_defaults.
# Without thruster_names the thrusters are the joints sorted by name (thruster_manager's order):
# front_port, front_starboard, rear_port, rear_starboard, vertical_front_port, ...
/**:
  ros__parameters:
    method: wls
    dofs: [surge, sway, heave, roll, pitch, yaw]
    body_frame: base_link               # must be urdf.control_frame
    wrench_timeout: 0.5
    urdf_file: ../urdf/bluerov2_heavy.urdf   # relative to this file; or use_robot_description: true in the node
    urdf:
      control_frame: base_link          # the link the wrench and moments are about; default base_link
      use_gz_plugin: true               # joints of <gazebo><plugin name="*systems::Thruster">; default true
      thruster_prefix: ""               # and/or joints whose name starts with this; default "" (off)
    dof_priority:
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
    thruster_defaults:                  # every thruster, unless thrusters.<name>.<key> says otherwise
      weight: 1.0
      curve: t200
    # thrusters:                        # per-thruster overrides, by joint name, e.g.:
    #   vertical_rear_port:
    #     enabled: false
