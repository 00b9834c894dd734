# A 16-thruster vehicle made for the network tests (tests/ros2/test_param_services_link.py):
# two rings of 8 thrusters, horizontal at z = -0.1 m and vertical at z = +0.1 m, so that the
# parameter services' replies for all parameters are several kilobytes. Not a real vehicle.
/**:
  ros__parameters:
    method: wls
    saturation: redistribute
    dofs: [surge, sway, heave, roll, pitch, yaw]
    body_frame: base_link
    wrench_timeout: 0.5
    publish_thruster_topics: false
    thruster_names: [horizontal_01, horizontal_02, horizontal_03, horizontal_04, horizontal_05, horizontal_06, horizontal_07, horizontal_08, vertical_01, vertical_02, vertical_03, vertical_04, vertical_05, vertical_06, vertical_07, vertical_08]
    curves:
      t200:
        type: table
        unit: us
        deadband: 0.2
        thrust:  [-40.0, -30.0, -20.0, -10.0, -2.0, 0.0, 2.0, 10.0, 20.0, 30.0, 40.0, 51.5]
        command: [1100.0, 1160.0, 1240.0, 1330.0, 1430.0, 1500.0, 1570.0, 1660.0, 1740.0, 1800.0, 1850.0, 1900.0]
    thrusters:
      horizontal_01:
        position: [0.277, 0.115, -0.100]
        direction: [-0.383, 0.924, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_02:
        position: [0.115, 0.277, -0.100]
        direction: [-0.383, 0.924, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_03:
        position: [-0.115, 0.277, -0.100]
        direction: [-0.924, -0.383, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_04:
        position: [-0.277, 0.115, -0.100]
        direction: [-0.924, -0.383, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_05:
        position: [-0.277, -0.115, -0.100]
        direction: [0.383, -0.924, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_06:
        position: [-0.115, -0.277, -0.100]
        direction: [0.383, -0.924, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_07:
        position: [0.115, -0.277, -0.100]
        direction: [0.924, 0.383, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      horizontal_08:
        position: [0.277, -0.115, -0.100]
        direction: [0.924, 0.383, 0.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_01:
        position: [0.277, 0.115, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_02:
        position: [0.115, 0.277, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_03:
        position: [-0.115, 0.277, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_04:
        position: [-0.277, 0.115, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_05:
        position: [-0.277, -0.115, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_06:
        position: [-0.115, -0.277, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_07:
        position: [0.115, -0.277, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
      vertical_08:
        position: [0.277, -0.115, 0.100]
        direction: [0.000, 0.000, 1.000]
        min_thrust: -40.0
        max_thrust: 51.5
        weight: 1.0
        curve: t200
        enabled: true
        max_rate: 0.0
