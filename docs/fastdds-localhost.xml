<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for ROS 2 tools (ros2cli, rclpy, rclcpp with rmw_fastrtps_cpp) that run
  on the SAME host as thrust_allocator. The tools' readers then advertise only 127.0.0.1,
  the node answers them in loopback-sized datagrams, and every parameter service reply
  arrives (`ros2 param list` and `ros2 param dump` included). Why this is needed:
  docs/ros2.md, "Parameter services across a network", and
  docs/rustdds-datafrag-inline-qos.md.

  One file for Fast DDS 2.x (Jazzy; Humble untested) and 3.x (Kilted), with or without
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; only the variable that loads it differs:

    Kilted (Fast DDS 3):     export FASTDDS_DEFAULT_PROFILES_FILE=/path/to/docs/fastdds-localhost.xml
    Jazzy (Fast DDS 2.14):   export FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/docs/fastdds-localhost.xml
    then:                         ros2 daemon stop; ros2 param list /thrust_allocator

  Fast DDS 2.x does not read FASTDDS_DEFAULT_PROFILES_FILE (it ignores the file silently);
  Fast DDS 3 reads FASTRTPS_DEFAULT_PROFILES_FILE too, with a deprecation warning.

  What each part does:
  * defaultUnicastLocatorList 127.0.0.1: every reader and writer of the tool (the service
    clients' reply readers included) advertises 127.0.0.1 only. This is what the node's
    replies are sized by, and the one part rmw_fastrtps leaves alone under
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (which adds a UDPv4 transport on every
    interface and a shared-memory one to the transports below, and advertises discovery
    on every interface).
  * the UDPv4 transport on 127.0.0.1 only, instead of the builtin transports (UDPv4 on every
    interface, shared memory): without LOCALHOST, discovery stays on loopback too.

  The node itself needs nothing (it is not Fast DDS). Tools using this profile reach only
  participants on this host. Tested by tests/ros2/test_param_services_link.py
  (test_single_host[profile], test_single_host[profile_localhost_range]) with rclpy of
  Kilted (Fast DDS 3.x) and of Jazzy (Fast DDS 2.14).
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
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
        <userTransports>
          <transport_id>udpv4_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
