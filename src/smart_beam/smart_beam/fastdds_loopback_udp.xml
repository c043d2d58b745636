<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile of the smart_beam runs (supervisor.ros_env): UDPv4 on the
  loopback interface only, no shared memory, discovery by unicast to the local ports.

  Why not ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: for that range rmw_fastrtps replaces the
  transports with its own shared-memory + UDP pair (FASTDDS_BUILTIN_TRANSPORTS is then
  ignored), and a participant killed with SIGKILL leaves its shared-memory port behind. A
  controller restarted after a SIGKILL could then stay deaf to the plant for a whole
  minute (seen once in CI). The runs set the range to SYSTEM_DEFAULT, so that rmw leaves
  this profile as it is.

  Lease of 3 s instead of Fast DDS's 20 s: a participant killed without saying goodbye
  stays matched until its lease expires, and a RELIABLE writer keeps every sample it has
  not acknowledged. Measured (python -m smart_beam.bench_dead_reader: a 50000-deep writer
  at 4 kHz, its reader stopped): the CPU cost of one publish grew from 80 us to 3.6, 8.0,
  11.2 and 21.2 times that in successive 5 s windows until the lease ran out; with this
  lease, 1.7 times in the first window, then below the live-reader cost.
  A plant that had lost its controller could not keep real time for those 20 s, and on a
  loaded machine fell behind for good.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>smart_beam_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <!-- participants per host that unicast discovery reaches (rmw_fastrtps uses 32) -->
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <!-- Every writer heartbeats every 0.1 s instead of Fast DDS's 3 s: a reader's
         acknowledgements, and the resending of what it missed, follow the heartbeat, so
         a wait_for_all_acked (the plant's exit, a lock-step open loop waiting for the
         logger) took up to 2.6 s with the default and at most 0.11 s with this. -->
    <data_writer profile_name="smart_beam_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <participant profile_name="smart_beam_udp_loopback" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>smart_beam_udp_loopback</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <!-- a unicast metatraffic locator, so that no multicast one is created -->
          <metatrafficUnicastLocatorList><locator/></metatrafficUnicastLocatorList>
          <discovery_config>
            <leaseDuration><sec>3</sec></leaseDuration>
            <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
          </discovery_config>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
