<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS (3.x, rmw_fastrtps_cpp) profile: every DataWriter sends a HEARTBEAT every 100 ms
  instead of the default 3 s. Load it with
      FASTDDS_DEFAULT_PROFILES_FILE=/path/to/heartbeat_100ms.xml
  in the environment of the rclpy/rclcpp process (it does nothing for rustdds).
  Why: if Fast DDS sends the first sample on a new reliable match before the rustdds reader
  has matched the writer, rustdds drops it and only asks for it again after the next
  heartbeat. Cost: one small HEARTBEAT per 100 ms per writer per matched reader locator.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <data_writer profile_name="kohonav_tests_default_datawriter" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
