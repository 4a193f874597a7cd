<?xml version="1.0" encoding="UTF-8" ?>
<!--
  dvslam Fast DDS 2.9 profiles. QoS lives here, not in code (DESIGN.md "QoS").
  Participant profiles (choose one per service with `transport.profile`):
    dvslam_local     all services on one host: shared memory + UDP on 127.0.0.1 only (the default)
    dvslam_loopback  UDP on 127.0.0.1 only (tests: "over loopback")
    dvslam_lan       every interface, multicast discovery (robot + backend on a LAN)
    dvslam_udp       every interface, UDP only (no shared memory; used across network namespaces)
  A Discovery Server (`fastdds discovery`) is selected at run time with transport.discovery_server or
  DVSLAM_DISCOVERY_SERVER=ip:port on top of dvslam_lan / dvslam_udp.
  Endpoint profiles: <stream>_writer / <stream>_reader for each stream of transport/topics.hpp.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>dvslam_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>64</maxInitialPeersRange>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>dvslam_udp_all</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>64</maxInitialPeersRange>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
      <!-- UDP for lossy links (Wi-Fi): every RTPS message fits one Ethernet frame, so a lost packet
           costs one DATA_FRAG that the reliable protocol repairs, not a whole 64 KB datagram (with
           10 % packet loss a 45-fragment IP datagram arrives 0.9^45 = 0.9 % of the time). -->
      <transport_descriptor>
        <transport_id>dvslam_udp_mtu</transport_id>
        <type>UDPv4</type>
        <maxMessageSize>1400</maxMessageSize>
        <maxInitialPeersRange>64</maxInitialPeersRange>
        <sendBufferSize>4194304</sendBufferSize>
        <receiveBufferSize>4194304</receiveBufferSize>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>dvslam_shm</transport_id>
        <type>SHM</type>
        <segment_size>16777216</segment_size>
        <port_queue_capacity>512</port_queue_capacity>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="dvslam_local">
      <rtps>
        <name>dvslam</name>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>dvslam_shm</transport_id>
          <transport_id>dvslam_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <participant profile_name="dvslam_loopback">
      <rtps>
        <name>dvslam</name>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports>
          <transport_id>dvslam_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <participant profile_name="dvslam_lan">
      <rtps>
        <name>dvslam</name>
        <userTransports>
          <transport_id>dvslam_shm</transport_id>
          <transport_id>dvslam_udp_all</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <participant profile_name="dvslam_wifi">
      <rtps>
        <name>dvslam</name>
        <userTransports>
          <transport_id>dvslam_udp_mtu</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <participant profile_name="dvslam_udp">
      <rtps>
        <name>dvslam</name>
        <userTransports>
          <transport_id>dvslam_udp_all</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <!-- images: the latest frames matter, old ones do not. RELIABLE over a short history (KEEP_LAST 4
         = 0.4 s at 10 Hz) with a 50 ms heartbeat: on a lossy link the missing fragments of the recent
         frames are repaired (a 300 KB image is ~220 fragments of 1400 bytes on dvslam_wifi: best effort
         would lose nearly every frame at 10 % packet loss), older frames are let go. Never blocks the
         camera (KEEP_LAST). -->
    <data_writer profile_name="image_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>4</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <publishMode><kind>ASYNCHRONOUS</kind></publishMode>
      </qos>
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="image_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>2</depth></historyQos></topic>
      <qos><reliability><kind>RELIABLE</kind></reliability></qos>
    </data_reader>

    <!-- camera info: latched for late joiners -->
    <data_writer profile_name="camera_info_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="camera_info_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- odometry: every sample (dead-reckoned, sequence numbered); deep history bridges short outages -->
    <data_writer profile_name="odometry_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1000</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <!-- A reliable reader delivers in order: a lost sample holds back the ones after it until it is
           repaired, and repair waits for a heartbeat (Fast DDS default: every 3 s). -->
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>50000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <!-- TRANSIENT_LOCAL: an estimator that matches the writer late still gets the samples since the
         start (up to the writer's 10 s), so instances started side by side begin at the same sample
         whatever their discovery order. -->
    <data_reader profile_name="odometry_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1000</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- features: reliable, a deep enough queue for a slow estimator, a link outage (retransmitted
         when the link returns) or a restarted estimator (TRANSIENT_LOCAL, read by the replay reader) -->
    <data_writer profile_name="features_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>150</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <publishMode><kind>ASYNCHRONOUS</kind></publishMode>
      </qos>
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="features_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>150</depth></historyQos></topic>
      <qos><reliability><kind>RELIABLE</kind></reliability></qos>
    </data_reader>
    <!-- The estimators' features reader (TRANSIENT_LOCAL): the writer's 15 s history brings a resumed
         estimator what it missed between its checkpoint and its restart (a crash loses no frame), and
         one that matched the front-end late the frames since the start. The other readers (place
         recognition) take the stream from when they join. -->
    <data_reader profile_name="features_replay_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>150</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- estimator outputs: a late subscriber gets the latest state -->
    <!-- poses: 10 s of history, so the poses published during a link outage reach the subscribers
         on the other side once it returns (a deeper history also serves late joiners) -->
    <data_writer profile_name="pose_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_writer>
    <data_reader profile_name="pose_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>100</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>
    <data_writer profile_name="map_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
        <publishMode><kind>ASYNCHRONOUS</kind></publishMode>
      </qos>
    </data_writer>
    <data_reader profile_name="map_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>
    <data_writer profile_name="diagnostics_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>50</depth></historyQos></topic>
      <qos><reliability><kind>RELIABLE</kind></reliability></qos>
    </data_writer>
    <data_reader profile_name="diagnostics_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>200</depth></historyQos></topic>
      <qos><reliability><kind>RELIABLE</kind></reliability></qos>
    </data_reader>

    <data_writer profile_name="place_match_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>20</depth></historyQos></topic>
      <qos><reliability><kind>RELIABLE</kind></reliability></qos>
    </data_writer>
    <data_reader profile_name="place_match_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>20</depth></historyQos></topic>
      <qos><reliability><kind>RELIABLE</kind></reliability></qos>
    </data_reader>

    <!-- ground truth: TRANSIENT_LOCAL, so a late subscriber (an estimator initialized from the ground
         truth, the evaluator) gets the start of the run too -->
    <data_writer profile_name="ground_truth_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>500</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
      <times>
        <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
      </times>
    </data_writer>
    <data_reader profile_name="ground_truth_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>500</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <durability><kind>TRANSIENT_LOCAL</kind></durability>
      </qos>
    </data_reader>

    <!-- status: 1 Hz heartbeat with a liveliness lease, so a dead service is noticed within 3 s -->
    <data_writer profile_name="status_writer">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>1</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <liveliness>
          <kind>AUTOMATIC</kind>
          <lease_duration><sec>3</sec></lease_duration>
          <announcement_period><sec>1</sec></announcement_period>
        </liveliness>
      </qos>
    </data_writer>
    <data_reader profile_name="status_reader">
      <topic><historyQos><kind>KEEP_LAST</kind><depth>50</depth></historyQos></topic>
      <qos>
        <reliability><kind>RELIABLE</kind></reliability>
        <liveliness>
          <kind>AUTOMATIC</kind>
          <lease_duration><sec>3</sec></lease_duration>
        </liveliness>
      </qos>
    </data_reader>
  </profiles>
</dds>
