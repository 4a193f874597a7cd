#include "dvslam/transport/participant.hpp"

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastdds/rtps/common/Locator.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>
#include <sys/statvfs.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <sstream>

#include "dvslam/core/log.hpp"

namespace dvslam::transport {

extern const char* const kBuiltinQosXml;  // generated from deploy/qos.xml
const char* builtin_qos_xml() { return kBuiltinQosXml; }

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

namespace {

std::string env_or(const char* name, const std::string& fallback) {
  const char* v = std::getenv(name);
  return (v && *v) ? std::string(v) : fallback;
}

std::mutex g_profiles_mutex;
std::set<std::string> g_loaded_profiles;

/// "ip:port" or "id@ip:port" → RemoteServerAttributes for a Fast DDS Discovery Server.
rtps::RemoteServerAttributes parse_server(const std::string& spec) {
  int id = 0;
  std::string rest = spec;
  if (const auto at = spec.find('@'); at != std::string::npos) {
    id = std::stoi(spec.substr(0, at));
    rest = spec.substr(at + 1);
  }
  const auto colon = rest.rfind(':');
  const std::string ip = colon == std::string::npos ? rest : rest.substr(0, colon);
  const int port = colon == std::string::npos ? 11811 : std::stoi(rest.substr(colon + 1));
  if (!rtps::IPLocator::isIPv4(ip)) throw TransportError("discovery server '" + spec + "': '" + ip + "' is not an IPv4 address");
  if (port <= 0 || port > 65535) throw TransportError("discovery server '" + spec + "': bad port");
  rtps::RemoteServerAttributes server;
  if (!rtps::get_server_client_default_guidPrefix(id, server.guidPrefix))
    throw TransportError("discovery server '" + spec + "': id " + std::to_string(id) + " out of range");
  rtps::Locator_t loc;
  rtps::IPLocator::setIPv4(loc, ip);
  loc.port = static_cast<uint32_t>(port);
  server.metatrafficUnicastLocatorList.push_back(loc);
  return server;
}

void add_security(dds::DomainParticipantQos& qos, const std::string& dir, const std::string& identity) {
  namespace fs = std::filesystem;
  auto file = [&](const std::string& name) {
    const fs::path p = fs::absolute(fs::path(dir) / name);
    if (!fs::exists(p)) throw TransportError("security: missing file " + p.string());
    return "file://" + p.string();
  };
  auto& props = qos.properties().properties();
  props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file("identity_ca.pem"));
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file(identity + "_cert.pem"));
  props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file(identity + "_key.pem"));
  props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca", file("permissions_ca.pem"));
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file("governance.p7s"));
  props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file(identity + "_permissions.p7s"));
  props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
}

/// With DDS Security, drop the shared-memory transport (UDP carries everything). Fast DDS 2.9's
/// authentication handshakes stall for good between some pairs of participants over SHM. Measured with
/// deploy/secure/local.yaml on one host (DVSLAM_LOG_LEVEL=debug logs each discovery and authentication):
/// with SHM + UDP, 8 pairs (15 of 588 one-sided handshakes, 12 runs) never authenticated — a silent,
/// permanent loss of every topic between the two; with UDP only, 0 of 1078 (22 runs).
void without_shared_memory(dds::DomainParticipantQos& qos, const std::string& profile) {
  namespace ft = eprosima::fastdds::rtps;
  auto& transports = qos.transport().user_transports;
  const auto before = transports.size();
  transports.erase(std::remove_if(transports.begin(), transports.end(),
                                  [](const auto& t) { return std::dynamic_pointer_cast<ft::SharedMemTransportDescriptor>(t) != nullptr; }),
                   transports.end());
  bool changed = transports.size() != before;
  const bool builtin = qos.transport().use_builtin_transports;  // the builtin set is UDPv4 + SHM
  const bool has_udp = std::any_of(transports.begin(), transports.end(),
                                   [](const auto& t) { return std::dynamic_pointer_cast<ft::UDPv4TransportDescriptor>(t) != nullptr; });
  if (builtin) {
    qos.transport().use_builtin_transports = false;
    changed = true;
  }
  if (transports.empty() || (builtin && !has_udp)) transports.push_back(std::make_shared<ft::UDPv4TransportDescriptor>());
  if (changed) core::logger("transport")->debug("profile {}: no shared memory with DDS Security (UDP only)", profile);
}

/// Fast DDS's shared-memory transport maps a segment per participant in /dev/shm (tmpfs, backed when
/// touched): a process whose segment cannot be backed dies of SIGBUS, without a word. A docker container
/// gets 64 MB of /dev/shm unless it runs with --ipc host or --shm-size, too little for the local
/// deployment's eight participants (7 services + the evaluator) of 16 MB. Warn below that size.
void warn_if_small_shm(const dds::DomainParticipantQos& qos, const std::string& profile) {
  namespace ft = eprosima::fastdds::rtps;
  std::uint64_t segment = 0;
  for (const auto& t : qos.transport().user_transports)
    if (const auto shm = std::dynamic_pointer_cast<ft::SharedMemTransportDescriptor>(t)) segment = std::max<std::uint64_t>(segment, shm->segment_size());
  struct statvfs st {};
  if (segment == 0 || ::statvfs("/dev/shm", &st) != 0) return;
  const std::uint64_t total = static_cast<std::uint64_t>(st.f_blocks) * st.f_frsize;
  if (total >= 8 * segment) return;
  core::logger("transport")->warn("profile {} uses shared memory ({} MB per participant) but /dev/shm holds {} MB: a process whose "
                                  "segment cannot be backed dies of SIGBUS (docker's default --shm-size is 64 MB); run the container "
                                  "with --ipc host or --shm-size 512m, or a UDP profile (DVSLAM_TRANSPORT_PROFILE=dvslam_loopback)",
                                  profile, segment >> 20, total >> 20);
}

}  // namespace

void ParticipantOptions::load(core::ConfigNode& n) {
  n.get("domain_id", domain_id, core::Range{-1, 232});
  n.get("qos_file", qos_file);
  n.get("profile", profile);
  n.get("name", name);
  n.get("discovery_server", discovery_server);
  n.get("peers", peers);
  n.get("security_dir", security_dir);
  n.get("security_identity", security_identity);
  n.get("no_writer_warn_s", no_writer_warn_s, core::Range{0, 3600});
}

ParticipantOptions ParticipantOptions::resolved() const {
  ParticipantOptions o = *this;
  if (o.domain_id < 0) {
    const std::string d = env_or("DVSLAM_DOMAIN_ID", env_or("ROS_DOMAIN_ID", "0"));
    try {
      o.domain_id = std::stoi(d);
    } catch (...) {
      throw TransportError("DVSLAM_DOMAIN_ID / ROS_DOMAIN_ID '" + d + "' is not a number");
    }
  }
  if (o.domain_id < 0 || o.domain_id > 232) throw TransportError("domain id " + std::to_string(o.domain_id) + " out of [0, 232]");
  if (o.qos_file.empty()) o.qos_file = env_or("DVSLAM_QOS_FILE", "");
  if (o.profile.empty()) o.profile = env_or("DVSLAM_TRANSPORT_PROFILE", "dvslam_local");
  if (o.discovery_server.empty()) o.discovery_server = env_or("DVSLAM_DISCOVERY_SERVER", "");
  if (o.peers.empty()) o.peers = env_or("DVSLAM_PEERS", "");
  if (o.security_dir.empty()) o.security_dir = env_or("DVSLAM_SECURITY_DIR", "");
  if (o.security_identity.empty()) o.security_identity = env_or("DVSLAM_SECURITY_IDENTITY", o.name);
  return o;
}

void load_profiles(const std::string& qos_file) {
  std::lock_guard<std::mutex> lock(g_profiles_mutex);
  const std::string key = qos_file.empty() ? "<builtin>" : qos_file;
  if (g_loaded_profiles.count(key)) return;
  auto* factory = dds::DomainParticipantFactory::get_instance();
  ReturnCode_t rc;
  if (qos_file.empty()) {
    const std::string xml = builtin_qos_xml();
    rc = factory->load_XML_profiles_string(xml.c_str(), xml.size());
  } else {
    if (!std::filesystem::exists(qos_file)) throw TransportError("QoS profiles file '" + qos_file + "' does not exist");
    rc = factory->load_XML_profiles_file(qos_file);
  }
  if (rc != ReturnCode_t::RETCODE_OK) throw TransportError("Fast DDS rejected the QoS profiles " + key);
  g_loaded_profiles.insert(key);
}

Participant::Participant(const ParticipantOptions& options)
    : opt_(options.resolved()),
      streams_(std::chrono::duration_cast<StreamWatch::Clock::duration>(std::chrono::duration<double>(opt_.no_writer_warn_s))) {
  load_profiles(opt_.qos_file);
  auto* factory = dds::DomainParticipantFactory::get_instance();
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(opt_.profile, qos) != ReturnCode_t::RETCODE_OK)
    throw TransportError("participant profile '" + opt_.profile + "' not found in the QoS profiles");
  qos.name(opt_.name);
  if (!opt_.discovery_server.empty() && !opt_.security_dir.empty())
    throw TransportError("DDS Security with a Discovery Server is not supported by Fast DDS 2.9 (its secure clients never match "
                         "and abort); use unicast peers (transport.peers / DVSLAM_PEERS) instead of " + opt_.discovery_server);
  if (!opt_.discovery_server.empty()) {
    auto& dc = qos.wire_protocol().builtin.discovery_config;
    dc.discoveryProtocol = rtps::DiscoveryProtocol_t::CLIENT;
    std::stringstream ss(opt_.discovery_server);
    std::string item;
    while (std::getline(ss, item, ',')) {
      if (!item.empty()) dc.m_DiscoveryServers.push_back(parse_server(item));
    }
    // Initial peers of the profile are not used by a client; the server does the discovery.
    qos.wire_protocol().builtin.initialPeersList.clear();
  }
  if (opt_.discovery_server.empty() && !opt_.peers.empty()) {
    // Unicast initial peers (port 0: Fast DDS probes the well-known ports of participant ids
    // 0..maxInitialPeersRange) on top of this host's loopback.
    auto& peers = qos.wire_protocol().builtin.initialPeersList;
    std::stringstream ss("127.0.0.1," + opt_.peers);
    std::string ip;
    std::set<std::string> seen;
    while (std::getline(ss, ip, ',')) {
      if (ip.empty() || !seen.insert(ip).second) continue;
      if (!rtps::IPLocator::isIPv4(ip)) throw TransportError("peers '" + opt_.peers + "': '" + ip + "' is not an IPv4 address");
      rtps::Locator_t loc;
      rtps::IPLocator::setIPv4(loc, ip);
      peers.push_back(loc);
    }
  }
  if (!opt_.security_dir.empty()) {
    add_security(qos, opt_.security_dir, opt_.security_identity);
    without_shared_memory(qos, opt_.profile);
  }
  warn_if_small_shm(qos, opt_.profile);
  events_.secure = !opt_.security_dir.empty();
  participant_ = factory->create_participant(opt_.domain_id, qos, &events_, dds::StatusMask::none());
  if (!participant_) {
    throw TransportError("cannot create DDS participant '" + opt_.name + "' (domain " + std::to_string(opt_.domain_id) +
                         ", profile " + opt_.profile + (opt_.security_dir.empty() ? "" : ", security " + opt_.security_dir) + ")");
  }
  publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (!publisher_ || !subscriber_) {
    participant_->delete_contained_entities();
    factory->delete_participant(participant_);
    throw TransportError("cannot create DDS publisher/subscriber");
  }
  core::logger("transport")->debug("participant '{}' on domain {} with profile {}{}", opt_.name, opt_.domain_id, opt_.profile,
                                   opt_.discovery_server.empty() ? "" : " (discovery server " + opt_.discovery_server + ")");
}

void Participant::Events::on_participant_discovery(dds::DomainParticipant*, rtps::ParticipantDiscoveryInfo&& info) {
  using S = rtps::ParticipantDiscoveryInfo;
  std::stringstream guid;
  guid << info.info.m_guid.guidPrefix;
  const std::string name = info.info.m_participantName.to_string();
  auto log = core::logger("transport");
  std::lock_guard<std::mutex> lock(mutex);
  switch (info.status) {
    case S::DISCOVERED_PARTICIPANT: {
      auto& r = remotes[guid.str()];
      r.name = name;
      r.discovered = std::chrono::steady_clock::now();
      r.has_identity = !info.info.identity_token_.is_nil();
      if (!secure) r.authenticated = true;
      log->info("discovered participant '{}' ({})", name, guid.str());
      break;
    }
    case S::REMOVED_PARTICIPANT:
    case S::DROPPED_PARTICIPANT:
      remotes.erase(guid.str());
      log->info("lost participant '{}' ({}, {})", name, guid.str(), info.status == S::REMOVED_PARTICIPANT ? "removed" : "lease expired");
      break;
    default:
      break;
  }
}

void Participant::Events::onParticipantAuthentication(dds::DomainParticipant*, rtps::ParticipantAuthenticationInfo&& info) {
  std::stringstream guid;
  guid << info.guid.guidPrefix;
  if (info.status == rtps::ParticipantAuthenticationInfo::AUTHORIZED_PARTICIPANT) {
    std::lock_guard<std::mutex> lock(mutex);
    auto& r = remotes[guid.str()];
    if (r.name.empty()) r.discovered = std::chrono::steady_clock::now();
    r.authenticated = true;
    r.has_identity = true;
    core::logger("transport")->debug("authenticated participant '{}' ({})", r.name, guid.str());
  } else {
    ++refused;
    core::logger("transport")->warn("refused participant {} at authentication (certificate or permissions)", guid.str());
  }
}

int Participant::remote_participants() const {
  std::lock_guard<std::mutex> lock(events_.mutex);
  return static_cast<int>(events_.remotes.size());
}

int Participant::plain_participants() const {
  std::lock_guard<std::mutex> lock(events_.mutex);
  return static_cast<int>(std::count_if(events_.remotes.begin(), events_.remotes.end(),
                                        [](const auto& kv) { return !kv.second.has_identity; }));
}

std::vector<std::string> Participant::unauthenticated_participants(std::chrono::steady_clock::duration older_than) {
  std::vector<std::string> out;
  const auto now = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(events_.mutex);
  for (auto& [guid, r] : events_.remotes) {
    if (r.authenticated || !r.has_identity || now - r.discovered < older_than) continue;
    out.push_back(r.name.empty() ? guid : r.name);
    if (!r.warned) {
      r.warned = true;
      core::logger("transport")->warn("participant '{}' ({}) was discovered {:.0f} s ago and has not completed authentication: "
                                      "nothing is exchanged with it",
                                      r.name, guid, std::chrono::duration<double>(now - r.discovered).count());
    }
  }
  return out;
}

Participant::~Participant() {
  if (participant_) {
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
}

dds::Topic* Participant::acquire_topic(const std::string& name, dds::TypeSupport type) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (auto it = topics_.find(name); it != topics_.end()) {
    if (it->second.first->get_type_name() != type.get_type_name())
      throw TransportError("topic '" + name + "' already exists with type " + it->second.first->get_type_name());
    ++it->second.second;
    return it->second.first;
  }
  if (participant_->find_type(type.get_type_name()).empty() && type.register_type(participant_) != ReturnCode_t::RETCODE_OK)
    throw TransportError("cannot register type " + type.get_type_name());
  dds::Topic* topic = participant_->create_topic(name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
  if (!topic) throw TransportError("cannot create topic '" + name + "' of type " + type.get_type_name());
  topics_[name] = {topic, 1};
  return topic;
}

void Participant::release_topic(dds::Topic* topic) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (auto it = topics_.begin(); it != topics_.end(); ++it) {
    if (it->second.first != topic) continue;
    if (--it->second.second == 0) {
      participant_->delete_topic(topic);
      topics_.erase(it);
    }
    return;
  }
}

dds::DataWriterQos Participant::writer_qos(const std::string& stream) const {
  dds::DataWriterQos qos;
  if (publisher_->get_datawriter_qos_from_profile(stream + "_writer", qos) != ReturnCode_t::RETCODE_OK)
    throw TransportError("data writer profile '" + stream + "_writer' not found in the QoS profiles");
  return qos;
}

dds::DataReaderQos Participant::reader_qos(const std::string& stream) const {
  dds::DataReaderQos qos;
  if (subscriber_->get_datareader_qos_from_profile(stream + "_reader", qos) != ReturnCode_t::RETCODE_OK)
    throw TransportError("data reader profile '" + stream + "_reader' not found in the QoS profiles");
  return qos;
}

}  // namespace dvslam::transport
