#include "dvslam/launcher/deployment.hpp"

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <set>

namespace dvslam::launcher {

namespace {
/// What a service config says about the feature frames it makes or reads (raw YAML: the service reads
/// and checks its own config; this only compares the deployment's parts).
struct FeatureEnd {
  std::string topic;
  bool frontend{false};
  bool mono{false};
};

std::optional<FeatureEnd> feature_end(const std::string& config) {
  YAML::Node y;
  try {
    y = YAML::LoadFile(config);
  } catch (const std::exception&) {
    return std::nullopt;  // the service reports its own config errors
  }
  auto text = [](const YAML::Node& n, const char* key, const std::string& def) {
    return n && n[key] && n[key].IsScalar() ? n[key].as<std::string>() : def;
  };
  if (const YAML::Node fe = y["feature_frontend"]; fe && fe.IsMap()) {
    return FeatureEnd{text(fe, "features_topic", "rt/dvslam/features"), true, text(fe, "mono", "false") == "true"};
  }
  if (const YAML::Node es = y["estimator"]; es && es.IsMap()) {
    const YAML::Node pl = es["pipeline"];
    return FeatureEnd{text(es, "features_topic", "rt/dvslam/features"), false,
                      text(pl && pl.IsMap() ? pl : YAML::Node(), "observation", "stereo_point") == "mono_pixel"};
  }
  return std::nullopt;
}
}  // namespace

void check_observation_kinds(const std::vector<ServiceSpec>& services, const std::string& file) {
  std::vector<std::pair<const ServiceSpec*, FeatureEnd>> ends;
  for (const auto& s : services)
    if (!s.config.empty())
      if (auto e = feature_end(s.config)) ends.emplace_back(&s, *e);
  for (const auto& [fe, f] : ends) {
    if (!f.frontend) continue;
    for (const auto& [es, e] : ends) {
      if (e.frontend || e.topic != f.topic || e.mono == f.mono) continue;
      throw core::ConfigError(
          es->config, "estimator.pipeline.observation",
          std::string(e.mono ? "mono_pixel" : "stereo_point") + ", but front-end '" + fe->name + "' (" + fe->config +
              ") publishes " + (f.mono ? "monocular frames (feature_frontend.mono: true)" : "stereo frames (feature_frontend.mono: false)") +
              " on " + f.topic + " in deployment " + file +
              (e.mono ? ": a monocular estimator needs the monocular front-end (deploy/mono.yaml)"
                      : ": monocular frames have no stereo points; use pipeline.observation: mono_pixel"));
    }
  }
}

Deployment Deployment::load(const std::string& path) {
  namespace fs = std::filesystem;
  auto root = core::ConfigNode::load_file(path);
  Deployment d;
  d.file = fs::absolute(path).string();
  const fs::path base = fs::absolute(path).parent_path();
  auto dep = root.child("deployment");
  dep.get("name", d.name);
  dep.get("startup_delay_s", d.startup_delay_s, core::Range{0, 600});
  dep.get("stop_timeout_s", d.stop_timeout_s, core::Range{0.1, 600});
  auto tr = dep.child("transport");
  tr.get("profile", d.transport_profile);
  tr.get("domain_id", d.domain_id, core::Range{-1, 232});
  tr.get("discovery_server", d.discovery_server);
  tr.get("peers", d.peers);
  tr.get("security_dir", d.security_dir);
  if (!d.security_dir.empty() && fs::path(d.security_dir).is_relative()) d.security_dir = (base / d.security_dir).string();

  if (!root.has("services") || !root.yaml()["services"].IsSequence()) root.fail("services", "expected a list of services");
  // Lists of mappings are read through a per-entry ConfigNode so that unknown keys are still caught.
  const YAML::Node list = root.yaml()["services"];
  std::set<std::string> names;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string where = "services[" + std::to_string(i) + "]";
    if (!list[i].IsMap()) root.fail(where, "expected a mapping");
    YAML::Emitter em;
    em << list[i];
    auto entry = core::ConfigNode::from_string(em.c_str(), path + " " + where);
    ServiceSpec s;
    entry.require("name", s.name);
    entry.require("program", s.program);
    entry.get("config", s.config);
    entry.get("args", s.args);
    if (entry.has("env")) {
      const YAML::Node env = entry.yaml()["env"];
      if (!env.IsMap()) entry.fail("env", "expected a mapping");
      for (const auto& kv : env) s.env[kv.first.as<std::string>()] = kv.second.as<std::string>();
      entry.consume("env");
    }
    entry.get("restart", s.restart, {"never", "on-failure", "always"});
    entry.get("max_restarts", s.max_restarts, core::Range{0, 1000000});
    entry.get("role", s.role, {"worker", "source"});
    entry.get("start_delay_s", s.start_delay_s, core::Range{0, 600});
    entry.get("service_args", s.service_args);
    entry.get("security_identity", s.security_identity);
    if (s.security_identity.empty()) {
      std::string id = fs::path(s.program).filename().string();
      if (id.rfind("dvslam-", 0) == 0) id = id.substr(7);
      for (char& ch : id)
        if (ch == '-') ch = '_';
      s.security_identity = id;
    }
    entry.finish();
    if (!names.insert(s.name).second) root.fail(where + ".name", "duplicate service name '" + s.name + "'");
    if (!s.config.empty() && fs::path(s.config).is_relative()) s.config = (base / s.config).lexically_normal().string();
    if (!s.config.empty() && !fs::exists(s.config)) root.fail(where + ".config", "file '" + s.config + "' does not exist");
    d.services.push_back(s);
  }
  root.consume("services");
  check_observation_kinds(d.services, d.file);
  auto ev = root.child("evaluator");
  ev.get("enabled", d.evaluator.enabled);
  ev.get("estimators", d.evaluator.estimators);
  ev.get("drain_s", d.evaluator.drain_s, core::Range{0, 600});
  ev.get("camera_service", d.evaluator.camera_service);
  ev.get("frontend_service", d.evaluator.frontend_service);
  ev.get("progress_period_s", d.evaluator.progress_period_s, core::Range{0.5, 3600});
  root.finish();
  return d;
}

std::vector<std::string> Deployment::apply_environment() {
  std::vector<std::string> changes;
  auto take = [&](const char* var, const std::string& key, std::string& value) {
    const char* v = std::getenv(var);
    if (!v || !*v || value == v) return;
    changes.push_back("transport." + key + " = " + v + " from " + var + " (the deployment file has " +
                      (value.empty() ? std::string("none") : value) + ")");
    value = v;
  };
  take("DVSLAM_TRANSPORT_PROFILE", "profile", transport_profile);
  take("DVSLAM_DISCOVERY_SERVER", "discovery_server", discovery_server);
  take("DVSLAM_PEERS", "peers", peers);
  std::string sec = security_dir;
  take("DVSLAM_SECURITY_DIR", "security_dir", sec);
  if (sec != security_dir) security_dir = std::filesystem::absolute(sec).string();
  const char* dvar = std::getenv("DVSLAM_DOMAIN_ID") && *std::getenv("DVSLAM_DOMAIN_ID") ? "DVSLAM_DOMAIN_ID" : "ROS_DOMAIN_ID";
  std::string domain = domain_id < 0 ? std::string() : std::to_string(domain_id);
  take(dvar, "domain_id", domain);
  if (!domain.empty() && domain != std::to_string(domain_id)) {
    char* end = nullptr;
    const long d = std::strtol(domain.c_str(), &end, 10);
    if (*end != '\0' || d < 0 || d > 232)
      throw core::ConfigError("environment", dvar, "'" + domain + "' is not a DDS domain id in [0, 232]");
    domain_id = static_cast<int>(d);
  }
  return changes;
}

std::vector<std::string> Deployment::security_identities(bool with_evaluator) const {
  std::vector<std::string> ids;
  if (security_dir.empty()) return ids;
  std::set<std::string> seen;
  for (const auto& s : services)
    if (s.service_args && seen.insert(s.security_identity).second) ids.push_back(s.security_identity);
  if (with_evaluator && seen.insert("evaluator").second) ids.push_back("evaluator");
  return ids;
}

std::vector<std::string> Deployment::missing_security_files(bool with_evaluator) const {
  namespace fs = std::filesystem;
  std::vector<std::string> missing;
  if (security_dir.empty()) return missing;
  std::vector<std::string> files = {"identity_ca.pem", "permissions_ca.pem", "governance.p7s"};
  for (const auto& id : security_identities(with_evaluator))
    for (const char* suffix : {"_cert.pem", "_key.pem", "_permissions.p7s"}) files.push_back(id + suffix);
  for (const auto& f : files) {
    const fs::path p = fs::path(security_dir) / f;
    if (!fs::exists(p)) missing.push_back(p.string());
  }
  return missing;
}

}  // namespace dvslam::launcher
