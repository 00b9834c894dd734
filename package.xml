<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <!-- The Cargo package (Cargo.toml, beside this file) has the same name; REP 144 allows no dashes. -->
  <name>rov_thrust_allocator</name>
  <version>0.1.0</version>
  <description>
    ROS 2 thrust allocation node for ROVs (pure Rust, ros2-client): maps a commanded body
    wrench to per-thruster thrust with QP, active-set WLS, pseudo-inverse, SVD or Walsh
    allocators. Ships params files for BlueROV2, BlueROV2 Heavy and UKWIAL, and a launch file.
  </description>
  <maintainer email="maintainers@rov-thrust-allocator.invalid">rov-thrust-allocator maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The node speaks DDS itself (ros2-client); it needs no ROS library to build or run. Its
       messages are defined by the interface package in msgs/, which other nodes need. -->
  <exec_depend>rov_thrust_allocator_msgs</exec_depend>
  <!-- launch/thrust_allocator.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <!-- colcon-ros-cargo + cargo-ament-build -->
    <build_type>ament_cargo</build_type>
  </export>
</package>
