# BlueROV2 Heavy with the geometry from its URDF (urdf/bluerov2_heavy.urdf): the same vehicle
# as bluerov2_heavy.yaml, whose T it equals column for column. The URDF gives which joints are
# thrusters (its gz-sim Thruster plugins) and each one's position and axis in base_link;
# this file gives the limits, once for all eight thrusters in thruster_defaults.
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
    curves:
      t200:                             # Blue Robotics T200 at 16 V, thrust -> ESC pulse width
        type: table
        unit: us
        deadband: 0.2
        thrust:  [-40.0, -30.0, -20.0, -10.0, -2.0, 0.0, 2.0, 10.0, 20.0, 30.0, 40.0, 51.5]   # N
        command: [1100.0, 1160.0, 1240.0, 1330.0, 1430.0, 1500.0, 1570.0, 1660.0, 1740.0, 1800.0, 1850.0, 1900.0]   # us
    thruster_defaults:                  # every thruster, unless thrusters.<name>.<key> says otherwise
      min_thrust: -40.0                 # N (T200 reverse at 16 V)
      max_thrust: 51.5                  # N (T200 forward at 16 V)
      weight: 1.0
      curve: t200
    # thrusters:                        # per-thruster overrides, by joint name, e.g.:
    #   vertical_rear_port:
    #     enabled: false
