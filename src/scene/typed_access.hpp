// Private header of the scene layer (src/scene/): step 4 of the parse pipeline, typed and
// validated access to the plain tree; every wrong value fails through Ctx with its key path.
#pragma once

#include "yaml_tree.hpp"

#include "icepd/scene/scene.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cstddef>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace icepd::scene_detail {

template <class E> using Choices = std::vector<std::pair<std::string, E>>;

template <class E> std::vector<std::string> names_of(const Choices<E>& c) {
  std::vector<std::string> out;
  for (const auto& [name, value] : c) out.push_back(name);
  return out;
}

struct NumRule {
  std::string expect; // "a positive number (m)"
  std::function<bool(double)> ok;
};

NumRule positive(const std::string& unit = "");
NumRule non_negative(const std::string& unit = "");

double as_number(const Ctx& ctx, const YAML::Node& n, const std::string& path, const NumRule& rule);
long as_integer(const Ctx& ctx, const YAML::Node& n, const std::string& path, long min);
std::string as_string(const Ctx& ctx, const YAML::Node& n, const std::string& path, bool non_empty);
bool as_bool(const Ctx& ctx, const YAML::Node& n, const std::string& path);

template <class E>
E as_choice(const Ctx& ctx, const YAML::Node& n, const std::string& path, const Choices<E>& c) {
  if (n.IsScalar())
    for (const auto& [name, value] : c)
      if (n.Scalar() == name) return value;
  ctx.fail(path, "expected one of " + list_words(names_of(c)) + ", " + found(n));
}

Vec3 as_vec3(const Ctx& ctx, const YAML::Node& n, const std::string& path, const std::string& unit);

// A YAML map being read: checks its type and its keys.
class MapView {
public:
  MapView(const Ctx& ctx, const YAML::Node& node, std::string path, const std::string& what)
      : ctx_(ctx), node_(node), path_(std::move(path)) {
    if (!node_.IsMap()) ctx_.fail(path_, "expected " + what + ", " + found(node_));
  }

  const std::string& path() const { return path_; }
  std::string sub(const std::string& key) const { return join(path_, key); }
  bool has(const std::string& key) const { return node_[key].IsDefined(); }
  YAML::Node at(const std::string& key) const { return node_[key]; }

  // Unknown keys are errors; the message lists the allowed keys and the nearest one.
  void allow(const std::vector<std::string>& keys, const std::string& context = "") const {
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      const std::string k = it->first.Scalar();
      if (std::find(keys.begin(), keys.end(), k) != keys.end()) continue;
      std::string msg = "unknown key" + context + "; allowed keys: " + list_words(keys);
      std::string best;
      std::size_t best_d = 3;
      for (const auto& cand : keys) {
        // A typo (small edit distance) or a shortened/extended name ("horizon").
        const bool prefix = k.size() >= 3 && (cand.rfind(k, 0) == 0 || k.rfind(cand, 0) == 0);
        std::size_t d = prefix ? 1 : edit_distance(k, cand);
        if (d < best_d) best_d = d, best = cand;
      }
      if (!best.empty()) msg += " (did you mean '" + best + "'?)";
      ctx_.fail(sub(k), msg);
    }
  }

  [[noreturn]] void missing(const std::string& key, const std::string& expect) const {
    ctx_.fail(sub(key), "missing required key (expected " + expect + ")");
  }
  void forbid(const std::string& key, const std::string& why) const {
    if (has(key)) ctx_.fail(sub(key), why);
  }

  double number(const std::string& key, const NumRule& rule) const {
    if (!has(key)) missing(key, rule.expect);
    return as_number(ctx_, at(key), sub(key), rule);
  }
  double number_or(const std::string& key, double def, const NumRule& rule) const {
    return has(key) ? as_number(ctx_, at(key), sub(key), rule) : def;
  }
  long integer_or(const std::string& key, long def, long min) const {
    return has(key) ? as_integer(ctx_, at(key), sub(key), min) : def;
  }
  std::string string(const std::string& key) const {
    if (!has(key)) missing(key, "a string");
    return as_string(ctx_, at(key), sub(key), true);
  }
  std::string string_or(const std::string& key, const std::string& def) const {
    return has(key) ? as_string(ctx_, at(key), sub(key), false) : def;
  }
  bool boolean_or(const std::string& key, bool def) const {
    return has(key) ? as_bool(ctx_, at(key), sub(key)) : def;
  }
  template <class E> E choice(const std::string& key, const Choices<E>& c) const {
    if (!has(key)) missing(key, "one of " + list_words(names_of(c)));
    return as_choice(ctx_, at(key), sub(key), c);
  }
  template <class E> E choice_or(const std::string& key, E def, const Choices<E>& c) const {
    return has(key) ? as_choice(ctx_, at(key), sub(key), c) : def;
  }
  Vec3 vec3(const std::string& key, const std::string& unit) const {
    if (!has(key)) missing(key, "a list of 3 numbers [x, y, z] (" + unit + ")");
    return as_vec3(ctx_, at(key), sub(key), unit);
  }
  Vec3 vec3_or(const std::string& key, Vec3 def, const std::string& unit) const {
    return has(key) ? as_vec3(ctx_, at(key), sub(key), unit) : def;
  }
  MapView map(const std::string& key, const std::string& what) const {
    if (!has(key)) missing(key, what);
    return MapView(ctx_, at(key), sub(key), what);
  }

private:
  const Ctx& ctx_;
  YAML::Node node_;
  std::string path_;
};

} // namespace icepd::scene_detail
