<?xml version="1.0" encoding="UTF-8"?>
<!--
  Loaded by every mrfdct_ros node (FASTRTPS_DEFAULT_PROFILES_FILE, unless already set).

  A service answers on its own writer, and rmw_fastrtps waits max_blocking_time (100 ms by
  default) for that writer to match the caller's response reader before it drops the answer
  with "failed to send response (timeout): client will not receive response". On a busy
  2-core machine discovery of a new client's reader took longer, and a StartCapture reply was
  lost (ros2/rmw_fastrtps#704 reads this profile for every service's response writer).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <publisher profile_name="service">
      <qos>
        <reliability>
          <max_blocking_time>
            <sec>5</sec>
          </max_blocking_time>
        </reliability>
      </qos>
    </publisher>
  </profiles>
</dds>
