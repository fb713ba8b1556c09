<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS default writer profile: a 0.1 s heartbeat period instead of 3 s.
     A reliable writer learns that its last samples arrived only from the acknowledgement
     a heartbeat asks for; the traversal waits for that before it sends more than a QoS
     depth. The traversal sets FASTRTPS_DEFAULT_PROFILES_FILE to this file itself when
     the variable is unset (and no DEFAULT_FASTRTPS_PROFILES.xml is in its working
     folder); a profile of one's own should set heartbeatPeriod the same way.
     The ROS QoS of each topic still applies on top of this profile. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="topomap_heartbeat" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>100000000</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
