<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of clutch_actuator: user data over UDPv4, not shared memory.

  With ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, rmw_fastrtps_cpp (Jazzy) turns
  Fast DDS's builtin transports off and installs its own shared-memory and
  UDPv4 transports, so FASTDDS_BUILTIN_TRANSPORTS is never read. Giving the
  participant a UDPv4 default unicast locator (any address, port computed as
  usual) makes every endpoint announce, and receive on, UDP only: no shared-
  memory port is opened, none is written to, and a killed peer cannot leave a
  port lock behind. Discovery is unchanged (UDPv4 unicast on this machine).

  scripts/env.sh points FASTRTPS_DEFAULT_PROFILES_FILE here (the name Fast DDS
  2.14 reads; FASTDDS_DEFAULT_PROFILES_FILE is read from 3.0 on) unless the
  user chose a transport or a profile. Figures: bench/bench_transport.py.

  A participant that stops announcing itself for 3 s (a process killed with
  SIGKILL says no goodbye) is dropped from the graph, its endpoints with it;
  Fast DDS's default is 20 s, during which a restarted plant_sim counts as a
  second writer on joint_states and the controller refuses to drive. The
  participant announces itself every second (a third of the lease).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="clutch_actuator_udp" is_default_profile="true">
      <rtps>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4/>
          </locator>
        </defaultUnicastLocatorList>
        <builtin>
          <discovery_config>
            <leaseDuration>
              <sec>3</sec>
            </leaseDuration>
            <leaseAnnouncement>
              <sec>1</sec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
