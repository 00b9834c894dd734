<?xml version="1.0"?>
<!--
  BlueROV2 Heavy: 8 T200 thrusters, written for this project from the public layout (the
  same geometry as params/bluerov2_heavy.yaml: vectored horizontal thrusters at +-45 deg at
  (+-0.14, +-0.10) m, verticals at (+-0.12, +-0.22) m, rounded to 1 cm; measure your own
  vehicle for precise work).

  Frame: REP 103 base_link (x forward, y left, z up), origin at the centre of gravity.
  Each thruster is a continuous joint whose axis (the propeller shaft, +x of the joint frame)
  is the direction of positive thrust; the joint origin's rpy turns it into place
  (fixed-axis roll, pitch, yaw). Each joint has a gz-sim Thruster plugin, as thruster_manager
  and gz-sim expect. Plain URDF: no xacro.
-->
<robot name="bluerov2_heavy">
  <link name="base_link">
    <inertial>
      <mass value="11.5"/>
      <inertia ixx="0.16" ixy="0" ixz="0" iyy="0.16" iyz="0" izz="0.16"/>
    </inertial>
  </link>

  <!-- front_starboard: horizontal, 45 deg: pushes forward-left -->
  <link name="front_starboard_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="front_starboard" type="continuous">
    <parent link="base_link"/>
    <child link="front_starboard_propeller"/>
    <origin xyz="0.14 -0.1 0.0" rpy="0 0 0.7853981633974483"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>front_starboard</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- front_port: horizontal, -45 deg: pushes forward-right -->
  <link name="front_port_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="front_port" type="continuous">
    <parent link="base_link"/>
    <child link="front_port_propeller"/>
    <origin xyz="0.14 0.1 0.0" rpy="0 0 -0.7853981633974483"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>front_port</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- rear_starboard: horizontal, 135 deg: pushes back-left -->
  <link name="rear_starboard_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="rear_starboard" type="continuous">
    <parent link="base_link"/>
    <child link="rear_starboard_propeller"/>
    <origin xyz="-0.14 -0.1 0.0" rpy="0 0 2.356194490192345"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>rear_starboard</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- rear_port: horizontal, -135 deg: pushes back-right -->
  <link name="rear_port_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="rear_port" type="continuous">
    <parent link="base_link"/>
    <child link="rear_port_propeller"/>
    <origin xyz="-0.14 0.1 0.0" rpy="0 0 -2.356194490192345"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>rear_port</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- vertical_front_starboard: vertical: pushes up -->
  <link name="vertical_front_starboard_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="vertical_front_starboard" type="continuous">
    <parent link="base_link"/>
    <child link="vertical_front_starboard_propeller"/>
    <origin xyz="0.12 -0.22 0.0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>vertical_front_starboard</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- vertical_front_port: vertical: pushes up -->
  <link name="vertical_front_port_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="vertical_front_port" type="continuous">
    <parent link="base_link"/>
    <child link="vertical_front_port_propeller"/>
    <origin xyz="0.12 0.22 0.0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>vertical_front_port</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- vertical_rear_starboard: vertical: pushes up -->
  <link name="vertical_rear_starboard_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="vertical_rear_starboard" type="continuous">
    <parent link="base_link"/>
    <child link="vertical_rear_starboard_propeller"/>
    <origin xyz="-0.12 -0.22 0.0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>vertical_rear_starboard</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>

  <!-- vertical_rear_port: vertical: pushes up -->
  <link name="vertical_rear_port_propeller">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="vertical_rear_port" type="continuous">
    <parent link="base_link"/>
    <child link="vertical_rear_port_propeller"/>
    <origin xyz="-0.12 0.22 0.0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <gazebo>
    <plugin filename="gz-sim-thruster-system" name="gz::sim::systems::Thruster">
      <namespace>bluerov2_heavy</namespace>
      <joint_name>vertical_rear_port</joint_name>
      <thrust_coefficient>0.02</thrust_coefficient>
      <fluid_density>1000</fluid_density>
      <propeller_diameter>0.076</propeller_diameter>
    </plugin>
  </gazebo>
</robot>
