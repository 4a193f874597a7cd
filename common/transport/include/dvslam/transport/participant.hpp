#pragma once
/// A DDS domain participant created from a Fast DDS XML profile (deploy/qos.xml), with the topics,
/// types, publisher and subscriber it owns (RAII: everything is deleted in the destructor).
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/transport/stream_watch.hpp"

namespace dvslam::transport {

/// Construction / configuration failures of the transport layer.
class TransportError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ParticipantOptions {
  /// DDS domain id; default from $DVSLAM_DOMAIN_ID, else $ROS_DOMAIN_ID, else 0.
  int domain_id{-1};
  /// Fast DDS XML profiles file; empty: $DVSLAM_QOS_FILE, else the copy of deploy/qos.xml built in.
  std::string qos_file;
  /// Participant profile in the XML (dvslam_local | dvslam_loopback | dvslam_lan | dvslam_udp | ...).
  /// Empty: $DVSLAM_TRANSPORT_PROFILE, else "dvslam_local".
  std::string profile;
  /// Participant name (shows in discovery tools); usually the service instance name.
  std::string name{"dvslam"};
  /// "ip:port" (or "id@ip:port") of a Fast DDS Discovery Server: the participant becomes its CLIENT.
  /// Empty: $DVSLAM_DISCOVERY_SERVER, else multicast/initial-peers discovery from the profile.
  std::string discovery_server;
  /// Unicast discovery peers "ip[,ip...]" (IPv4; simple discovery without multicast, e.g. with DDS
  /// Security, which Fast DDS 2.9's Discovery Server does not support). 127.0.0.1 is added so that the
  /// participants of this host find each other. Ignored with a discovery server. Empty: $DVSLAM_PEERS,
  /// else the profile's initial peers / multicast.
  std::string peers;
  /// DDS Security: a folder with identity_ca.pem, permissions_ca.pem, governance.p7s,
  /// <name>_cert.pem, <name>_key.pem, <name>_permissions.p7s (see deploy/security). Empty:
  /// $DVSLAM_SECURITY_DIR, else no security.
  std::string security_dir;
  /// Identity used for the security files: $DVSLAM_SECURITY_IDENTITY, else the name.
  std::string security_identity;
  /// s a reader may go without a matched writer (at start, or after its writers went away) before the
  /// status reports it (`transport.no_writer`, StreamWatch) and the log warns (`no_writer_warn_s`).
  double no_writer_warn_s{5.0};

  /// Read the `transport:` section of a service config.
  void load(core::ConfigNode& n);
  /// Fill unset fields from the environment and defaults; throws TransportError when invalid.
  ParticipantOptions resolved() const;
};

class Participant {
 public:
  explicit Participant(const ParticipantOptions& options);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  eprosima::fastdds::dds::DomainParticipant* dds() { return participant_; }
  eprosima::fastdds::dds::Publisher* publisher() { return publisher_; }
  eprosima::fastdds::dds::Subscriber* subscriber() { return subscriber_; }
  const ParticipantOptions& options() const { return opt_; }

  /// Remote participants discovered and not gone since (with DDS Security: authenticated or not).
  int remote_participants() const;
  /// With DDS Security: remote participants refused at authentication (counted once per event).
  int refused_participants() const { return events_.refused.load(); }
  /// With DDS Security: names of the remote participants that announced a security identity, were
  /// discovered at least `older_than` ago and whose authentication handshake has not completed (nothing
  /// flows between them and us). The first time a participant shows up here a warning is logged.
  /// Plain participants (no identity: refused by design) are not listed; see plain_participants().
  std::vector<std::string> unauthenticated_participants(std::chrono::steady_clock::duration older_than);
  /// With DDS Security: plain participants (no security identity) seen on the domain and not gone.
  int plain_participants() const;
  /// True when this participant runs DDS Security.
  bool secure() const { return !opt_.security_dir.empty(); }
  /// The readers of this participant and whether they have matched a writer (every RawReader registers).
  StreamWatch& streams() { return streams_; }

  /// The topic `name` of type `type` (registered on first use); shared between endpoints.
  eprosima::fastdds::dds::Topic* acquire_topic(const std::string& name, eprosima::fastdds::dds::TypeSupport type);
  void release_topic(eprosima::fastdds::dds::Topic* topic);

  /// QoS of the "<stream>_writer" / "<stream>_reader" profiles; throws TransportError if missing.
  eprosima::fastdds::dds::DataWriterQos writer_qos(const std::string& stream) const;
  eprosima::fastdds::dds::DataReaderQos reader_qos(const std::string& stream) const;

 private:
  /// Logs (logger "transport") and tracks discovery and authentication events of remote participants.
  struct Events : eprosima::fastdds::dds::DomainParticipantListener {
    struct Remote {
      std::string name;
      std::chrono::steady_clock::time_point discovered;
      bool authenticated{false};
      bool has_identity{false};  ///< it announced a DDS Security identity (a plain participant does not)
      bool warned{false};
    };
    bool secure{false};
    mutable std::mutex mutex;
    std::map<std::string, Remote> remotes;  ///< by GUID prefix
    std::atomic<int> refused{0};
    void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                  eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override;
    void onParticipantAuthentication(eprosima::fastdds::dds::DomainParticipant*,
                                     eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override;
  };

  ParticipantOptions opt_;
  Events events_;
  StreamWatch streams_;
  eprosima::fastdds::dds::DomainParticipant* participant_{nullptr};
  eprosima::fastdds::dds::Publisher* publisher_{nullptr};
  eprosima::fastdds::dds::Subscriber* subscriber_{nullptr};
  std::mutex mutex_;
  std::map<std::string, std::pair<eprosima::fastdds::dds::Topic*, int>> topics_;
};

/// Load an XML profiles file (or the built-in one for an empty path) into the process-wide factory,
/// once per path. Throws TransportError when Fast DDS rejects it.
void load_profiles(const std::string& qos_file);

/// The built-in copy of deploy/qos.xml.
const char* builtin_qos_xml();

}  // namespace dvslam::transport
