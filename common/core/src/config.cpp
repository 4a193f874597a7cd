#include "dvslam/core/config.hpp"

#include <fstream>
#include <functional>
#include <sstream>

namespace dvslam::core {

ConfigNode ConfigNode::load_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "<file>", "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return from_string(ss.str(), path);
}

ConfigNode ConfigNode::from_string(const std::string& text, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, "<file>", std::string("YAML parse error: ") + e.what());
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw ConfigError(name, "<root>", "top level must be a mapping");
  return ConfigNode(root, std::make_shared<State>(State{name, {}, {}}), "");
}

ConfigNode ConfigNode::empty(const std::string& name) { return from_string("{}", name); }

bool ConfigNode::has(const std::string& key) const { return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull(); }

ConfigNode ConfigNode::child(const std::string& key) {
  if (!has(key)) return ConfigNode(YAML::Node(YAML::NodeType::Map), state_, path(key));
  mark(key);
  YAML::Node c = node_[key];
  if (!c.IsMap()) fail(key, "wrong type: expected a mapping");
  return ConfigNode(c, state_, path(key));
}

std::vector<ConfigNode> ConfigNode::sequence(const std::string& key) {
  std::vector<ConfigNode> out;
  if (!has(key)) return out;
  mark(key);
  YAML::Node seq = node_[key];
  if (!seq.IsSequence()) fail(key, "wrong type: expected a list of mappings");
  for (std::size_t i = 0; i < seq.size(); ++i) {
    const std::string elem = key + "[" + std::to_string(i) + "]";
    if (!seq[i].IsMap()) fail(elem, "wrong type: expected a mapping");
    state_->used.insert(path(elem));  // finish() checks the keys of elements read this way
    out.push_back(ConfigNode(seq[i], state_, path(elem)));
  }
  return out;
}

std::vector<std::string> ConfigNode::keys() const {
  std::vector<std::string> out;
  if (!node_.IsMap()) return out;
  for (const auto& kv : node_) out.push_back(kv.first.as<std::string>());
  return out;
}

bool ConfigNode::get(const std::string& key, std::string& out, const std::set<std::string>& choices) {
  std::string tmp = out;
  if (!get(key, tmp)) return false;
  if (!choices.count(tmp)) {
    std::string list;
    for (const auto& c : choices) list += (list.empty() ? "" : ", ") + c;
    fail(key, "invalid value '" + tmp + "' (expected one of: " + list + ")");
  }
  out = tmp;
  return true;
}

void ConfigNode::check_unused(const YAML::Node& n, const std::string& prefix) const {
  if (!n.IsMap()) return;
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    const std::string full = prefix.empty() ? k : prefix + "." + k;
    if (!state_->used.count(full)) throw ConfigError(state_->file, full, "unknown key");
    if (kv.second.IsMap()) check_unused(kv.second, full);
    if (kv.second.IsSequence()) {
      // Elements of sequences read through sequence(): their keys are checked too.
      for (std::size_t i = 0; i < kv.second.size(); ++i) {
        const std::string elem = full + "[" + std::to_string(i) + "]";
        if (kv.second[i].IsMap() && state_->used.count(elem)) check_unused(kv.second[i], elem);
      }
    }
  }
}

void ConfigNode::finish() const { check_unused(node_, prefix_); }

void ConfigNode::consume(const std::string& key) const {
  if (!has(key)) return;
  std::function<void(const YAML::Node&, const std::string&)> mark_all = [&](const YAML::Node& n, const std::string& p) {
    state_->used.insert(p);
    if (n.IsMap())
      for (const auto& kv : n) mark_all(kv.second, p + "." + kv.first.as<std::string>());
  };
  mark_all(node_[key], path(key));
}

void ConfigNode::record(const std::string& key, const std::string& value) const {
  const std::string full = path(key);
  for (auto& [k, v] : state_->effective) {
    if (k == full) {
      v = value;
      return;
    }
  }
  state_->effective.emplace_back(full, value);
}

std::string ConfigNode::effective() const {
  std::string out;
  for (const auto& [k, v] : state_->effective) out += k + ": " + v + "\n";
  return out;
}

void ConfigNode::fail(const std::string& key, const std::string& reason) const {
  throw ConfigError(state_->file, path(key), reason);
}

}  // namespace dvslam::core
