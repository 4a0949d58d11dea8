<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS on UDP over the loopback interface only: no shared memory, no multicast, nothing
  leaves the machine. For pipelines whose nodes may be killed while their peers run on (a
  process killed holding a peer's shared-memory port lock stalls that peer for Fast DDS's 1 s
  lock timeout). Use it with
      FASTRTPS_DEFAULT_PROFILES_FILE=<this file> ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
  (under LOCALHOST rmw_fastrtps sets transports of its own, shared memory included, whatever
  this profile or FASTDDS_BUILTIN_TRANSPORTS say). docs/architecture.md, "Topics".
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <!-- participants (processes) per domain that discovery tries on this host -->
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_loopback" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp_loopback</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
</profiles>
