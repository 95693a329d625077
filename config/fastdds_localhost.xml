<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile for this workspace: fast discovery on one machine.
     Default announcements made the first message wait about 3 s; 20 initial
     announcements at 50 ms and a 0.5 s lease announcement bring it to about
     0.1 s (measured, see ../shared/ENVIRONMENT.md). -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="cpg_flight_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period>
              <sec>0</sec>
              <nanosec>50000000</nanosec>
            </period>
          </initialAnnouncements>
          <leaseAnnouncement>
            <sec>0</sec>
            <nanosec>500000000</nanosec>
          </leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
