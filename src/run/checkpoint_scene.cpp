// Which scene keys a restart may change: the effective YAML flattened to "path = value" lines,
// compared and hashed without the keys that may change.
#include "checkpoint_internal.hpp"

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <cstdio>
#include <map>

namespace icepd {

namespace {

// ---------------------------------------------------------------------------------------------
// Scene comparison: flatten the YAML tree to "path = value" lines.

void flatten(const YAML::Node& node, const std::string& path,
             std::map<std::string, std::string>& out) {
  if (node.IsMap()) {
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      flatten(kv.second, path.empty() ? key : path + "." + key, out);
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i)
      flatten(node[i], path + "." + std::to_string(i), out);
    if (node.size() == 0) out[path] = "[]";
  } else if (node.IsScalar()) {
    out[path] = node.Scalar();
  } else {
    out[path] = "~";
  }
}

bool may_change_on_restart(const std::string& key) {
  auto under = [&](const std::string& prefix) {
    return key == prefix || key.rfind(prefix + ".", 0) == 0;
  };
  return under("description") || under("output") || under("checkpoint") || under("time.end_time") ||
         under("time.steps");
}

std::map<std::string, std::string> essential_keys(const std::string& yaml) {
  std::map<std::string, std::string> all, kept;
  flatten(YAML::Load(yaml), "", all);
  for (const auto& [k, v] : all)
    if (!may_change_on_restart(k)) kept[k] = v;
  return kept;
}

} // namespace

std::string scene_hash(const std::string& yaml) {
  std::uint64_t h = 1469598103934665603ULL; // FNV-1a over the essential "key=value" lines
  for (const auto& [k, v] : essential_keys(yaml))
    for (unsigned char c : k + "=" + v + "\n") h = (h ^ c) * 1099511628211ULL;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string scene_difference(const std::string& written_scene_yaml, const Scene& scene) {
  const auto before = essential_keys(written_scene_yaml);
  const auto now = essential_keys(scene.yaml_text);
  auto b = before.begin();
  auto n = now.begin();
  const std::string rule = " (only description, time.end_time, time.steps, output.* and "
                           "checkpoint.* may change on restart)";
  while (b != before.end() || n != now.end()) {
    if (n == now.end() || (b != before.end() && b->first < n->first))
      return "key '" + b->first + "' is '" + b->second + "' there and absent here" + rule;
    if (b == before.end() || n->first < b->first)
      return "key '" + n->first + "' is '" + n->second + "' here and absent there" + rule;
    if (b->second != n->second)
      return "key '" + b->first + "' is '" + b->second + "' there and '" + n->second + "' here" +
             rule;
    ++b;
    ++n;
  }
  return "";
}

} // namespace icepd
