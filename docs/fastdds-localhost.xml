<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for ROS 2 tools (ros2cli, rclpy, rclcpp with rmw_fastrtps_cpp) that run
  on the SAME host as thrust_allocator: UDPv4 on 127.0.0.1 only, the builtin transports
  (UDPv4 on every interface, shared memory) off. The tools then advertise only loopback
  locators, the node answers them in loopback-sized datagrams, and every parameter service
  reply arrives (`ros2 param list` and `ros2 param dump` included). Why this is needed:
  README.md, "Drive it from ROS 2", and docs/rustdds-datafrag-inline-qos.md.

  Use (every shell that runs a ROS 2 tool against the node):
    export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/rov-thrust-allocator/docs/fastdds-localhost.xml
    ros2 param list /thrust_allocator
  The node itself needs nothing (it is not Fast DDS). Tools using this profile reach only
  participants on this host. Tested by tests/ros2/test_param_services_link.py
  (test_single_host[profile]).
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udpv4_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rov_thrust_allocator_localhost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
