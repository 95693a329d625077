<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for this workspace (FASTRTPS_DEFAULT_PROFILES_FILE, set by env.sh):
     localhost both ways, and fast discovery on one machine.

     Transports: shared memory and UDPv4 bound to the loopback interface only
     (interfaceWhiteList 127.0.0.1), instead of the built-in ones, whose UDP sockets
     listen on every interface: with those, a peer elsewhere that named this machine's
     address as a static peer discovered the nodes and was heard, although
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps outbound discovery on localhost
     (docs/faults.md; tests/test_single_writer.py proves it with a peer in a network
     namespace of its own).

     Discovery: default announcements made the first message wait about 3 s; 20
     initial announcements at 50 ms and a 0.5 s lease announcement bring it to about
     0.1 s (measured, see ../shared/ENVIRONMENT.md). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>cpg_shm</transport_id>
      <type>SHM</type>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>cpg_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="cpg_flight_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>cpg_shm</transport_id>
        <transport_id>cpg_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period>
              <sec>0</sec>
              <nanosec>50000000</nanosec>
            </period>
          </initialAnnouncements>
          <!-- A participant that stopped announcing (a node killed) leaves the graph
               after 2 s instead of 20 s: the simulator's single_writer then takes the
               restarted CPG's commands that much sooner. -->
          <leaseDuration>
            <sec>2</sec>
            <nanosec>0</nanosec>
          </leaseDuration>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
