<?xml version="1.0" encoding="UTF-8" ?>
<!--
  The guide's Fast DDS profile (Fast DDS 2.14, ROS 2 Jazzy's rmw_fastrtps_cpp).
  guide_bringup's launch files point FASTRTPS_DEFAULT_PROFILES_FILE here (guide_bringup.middleware),
  and so do the tests and benches that start the camera. Why (docs/topic-graph.md, "Middleware"):
  a 640 x 480 16UC1 depth image is 614 400 bytes; Fast DDS's default shared-memory segment is
  512 KB per participant, so one image's fragments cannot all sit in the camera's segment at once,
  buffers a slow reader has not consumed yet are recycled under it, and a best-effort sample
  with one fragment missing is lost. A 16 MB segment holds the last few depth images, their PNG
  copies and everything else a participant sends while its readers are starved of CPU.
  The transports are otherwise the defaults: shared memory between processes of one machine,
  UDPv4 for everything else (discovery's initial peers, another machine's nodes).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>guide_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
        <port_queue_capacity>1024</port_queue_capacity>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>guide_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="guide_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>guide_shm</transport_id>
          <transport_id>guide_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
