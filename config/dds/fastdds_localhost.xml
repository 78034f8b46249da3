<?xml version="1.0" encoding="UTF-8"?>
<!--
  roller_rig: the loopback-only Fast DDS participant profile (Fast DDS 2.14, the Jazzy wheels'),
  applied when ROS_AUTOMATIC_DISCOVERY_RANGE is LOCALHOST (README, "Lab network"; issue 15).

  Why a profile: under LOCALHOST, rmw_fastrtps (jazzy, rmw_fastrtps_shared_cpp/src/participant.cpp)
  replaces the builtin transports with SHM plus a UDPv4 transport that has no interface
  whitelist, so a participant binds 0.0.0.0 and sends from every LAN address although it
  only discovers peers on 127.0.0.1. Appending to that list cannot remove rmw's UDPv4
  transport, so the node executables (rig_ros_common/ros_support.default_to_localhost) run
  rmw with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT and this profile, which sets what
  rmw's LOCALHOST sets itself, on loopback:
    - transports: UDPv4 allowed on the loopback interface only (interfaces/allowlist,
      Fast DDS >= 2.14, the successor of interfaceWhiteList); no builtin transports and
      no shared memory. A process killed while it creates its shared-memory port leaves
      the segment uninitialised (/dev/shm/fastrtps_portNNNN, 0 bytes), and the next
      participant that opens that port spins in boost::interprocess forever
      (SharedMemGlobal::open_port_internal; eProsima/Fast-DDS#1144, #3490). Seen here: a
      rig_sim started by hil-check hung 9 min in rcl_node_init after the tests had
      SIGKILLed nodes (issue 15). Loopback UDP cannot be left in such a state;
    - discovery: no multicast; unicast announcements to 127.0.0.1 for participant ids
      0..31 (maxInitialPeersRange 32, rmw's LOCALHOST value: one participant per process);
    - participant announcements every 0.25 s instead of Fast DDS's 3 s (leaseAnnouncement;
      the lease stays 20 s). Measured: a new participant found one already running after
      0.12 s or, when the first exchange missed, only at its next periodic announcement,
      2.0-2.6 s later (3 of 8 tries); with 0.25 s, 0.12-0.37 s (10 tries). A lock-step
      rig_sim that pairs with the force publishers it sees (rig_sim/node.py PAIRING_SETTLE_S)
      had paired with the wrong one while the driver was still undiscovered (issue 15).
  Processes that are not roller_rig's (ros2 CLI) see it through the environment file's
  FASTRTPS_DEFAULT_PROFILES_FILE; rmw then adds its own transports beside these.
  Never applied over a profile the user set, nor under SUBNET (the lab network).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>roller_rig_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaces>
          <allowlist>
            <interface name="127.0.0.1"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="roller_rig_localhost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>roller_rig_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>250000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
