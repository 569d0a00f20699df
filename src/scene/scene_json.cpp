// Scene -> resolved JSON (scene.json, checkpoints, `icepd scene`) and the key-by-key comparison
// of two resolved scenes that decides whether a checkpoint may be continued.
#include "icepd/scene/scene_json.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <map>

namespace icepd {

namespace {

SceneJson vec3(const Vec3& v) {
  return SceneJson::array({v[0], v[1], v[2]});
}

SceneJson box(const Vec3& lo, const Vec3& hi) {
  return {{"min", vec3(lo)}, {"max", vec3(hi)}};
}

SceneJson material_json(const Material& m) {
  const bool corr = m.model == ModelKind::Correspondence;
  SceneJson j = {{"model", scene_word(m.model)},
                 {"density", m.density},
                 {"youngs_modulus", m.youngs_modulus},
                 {"poisson_ratio", m.poisson_ratio},
                 {"influence", scene_word(m.influence)}};
  if (corr) j["stress"] = scene_word(m.stress); // an error for the other models
  if (corr) j["formulation"] = scene_word(m.formulation);
  SceneJson failure = {{"type", scene_word(m.failure.kind)}};
  if (m.failure.kind != FailureKind::None) {
    const bool stretch = m.failure.kind == FailureKind::CriticalStretch;
    const std::string key = stretch ? "critical_stretch" : "critical_equivalent_strain";
    const double value =
        stretch ? m.failure.critical_stretch : m.failure.critical_equivalent_strain;
    // Given G_c and the value derived from it, so a restart also compares the relation's result.
    if (m.failure.fracture_energy > 0.0) {
      failure["fracture_energy"] = m.failure.fracture_energy;
      failure["derived_" + key] = value;
    } else {
      failure[key] = value;
    }
    failure["broken_bonds"] = scene_word(m.failure.broken_bonds);
    // Only with a dashpot, so the resolved scenes (and restart checks) of earlier runs stand.
    if (m.failure.restitution != 1.0) failure["restitution"] = m.failure.restitution;
  }
  j["failure"] = failure;
  if (corr) {
    SceneJson stab = {{"type", scene_word(m.stabilization.kind)}};
    if (m.stabilization.kind != StabilizationKind::None)
      stab["coefficient"] = m.stabilization.coefficient;
    j["stabilization"] = stab;
  }
  return j;
}

SceneJson shape_json(const Shape& s) {
  if (s.kind == ShapeKind::Box)
    return {{"type", scene_word(s.kind)}, {"min", vec3(s.min)}, {"max", vec3(s.max)}};
  return {{"type", scene_word(s.kind)},
          {"base", vec3(s.base)},
          {"axis", axis_word(s.axis)},
          {"radius", s.radius},
          {"length", s.length}};
}

SceneJson body_json(const Body& b) {
  SceneJson j = {{"name", b.name}, {"rigid", b.rigid}};
  if (b.rigid) {
    j["representation"] = scene_word(b.representation);
    j["motion"] = {{"velocity", vec3(b.motion.velocity)}, {"ramp_time", b.motion.ramp_time}};
  } else {
    j["material"] = b.material;
    j["initial_velocity"] = vec3(b.initial_velocity);
  }
  j["shape"] = shape_json(b.shape);
  return j;
}

SceneJson boundary_json(const Boundary& bc) {
  SceneJson j = {{"name", bc.name}, {"body", bc.body}, {"type", scene_word(bc.kind)}};
  if (bc.kind == BoundaryKind::Velocity) j["velocity"] = vec3(bc.velocity);
  SceneJson region = {{"type", scene_word(bc.region.kind)}};
  if (bc.region.kind == RegionKind::Box) {
    region["min"] = vec3(bc.region.min);
    region["max"] = vec3(bc.region.max);
  } else if (bc.region.kind == RegionKind::Edges) {
    SceneJson sides = SceneJson::array();
    for (int side : bc.region.sides) sides.push_back(side_word(side));
    region["sides"] = sides;
    region["layers"] = bc.region.layers;
  }
  j["region"] = region;
  return j;
}

std::string dump(const SceneJson& j, int indent = -1) {
  return j.dump(indent, ' ', false, SceneJson::error_handler_t::replace);
}

std::string value_text(const SceneJson& j) {
  if (j.is_string()) {
    const std::string quoted = dump(j); // JSON escapes, invalid UTF-8 replaced
    std::string out(1, '\'');           // built by appending: GCC 12 warns (-Wrestrict) on "'" + s
    out.append(quoted, 1, quoted.size() - 2);
    return out.append(1, '\'');
  }
  return dump(j);
}

bool is_leaf(const SceneJson& j) {
  if (j.is_object()) return false;
  if (!j.is_array()) return true;
  return std::none_of(j.begin(), j.end(), [](const SceneJson& e) { return e.is_structured(); });
}

// Key path -> leaf value (scalars and lists of scalars).
void flatten(const SceneJson& j, const std::string& path, std::map<std::string, SceneJson>& out) {
  if (is_leaf(j)) {
    out[path] = j;
    return;
  }
  const auto child = [&](const std::string& key) { return path.empty() ? key : path + "." + key; };
  if (j.is_object())
    for (const auto& [key, value] : j.items()) flatten(value, child(key), out);
  else
    for (std::size_t i = 0; i < j.size(); ++i) flatten(j[i], child(std::to_string(i)), out);
}

bool same_value(const SceneJson& a, const SceneJson& b) {
  if (a.is_number() && b.is_number()) return a.get<double>() == b.get<double>();
  if (a.is_array() && b.is_array())
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), same_value);
  return a == b;
}

} // namespace

SceneJson scene_json(const Scene& sc) {
  SceneJson j = {{"name", sc.name}, {"description", sc.description}};
  if (sc.has_domain) j["domain"] = box(sc.domain_min, sc.domain_max);
  j["lattice"] = {{"spacing", sc.spacing},
                  {"horizon_factor", sc.horizon_factor},
                  {"family", scene_word(sc.family)},
                  {"jitter", sc.jitter},
                  {"seed", sc.jitter_seed}};
  j["partition"] = scene_word(sc.partition);
  SceneJson materials = SceneJson::object();
  for (const Material& m : sc.materials) materials[m.name] = material_json(m);
  j["materials"] = materials;
  SceneJson bodies = SceneJson::array();
  for (const Body& b : sc.bodies) bodies.push_back(body_json(b));
  j["bodies"] = bodies;
  SceneJson boundaries = SceneJson::array();
  for (const Boundary& bc : sc.boundaries) boundaries.push_back(boundary_json(bc));
  j["boundaries"] = boundaries;
  j["contact"] = {{"enabled", sc.contact.enabled},
                  {"stiffness_factor", sc.contact.stiffness_factor},
                  {"radius_factor", sc.contact.radius_factor},
                  {"damping_ratio", sc.contact.damping_ratio}};
  SceneJson time = SceneJson::object();
  time["dt"] = sc.time.dt_auto ? SceneJson("auto") : SceneJson(sc.time.dt);
  time["safety_factor"] = sc.time.safety_factor;
  if (sc.time.end_time > 0) time["end_time"] = sc.time.end_time; // 0 = not given
  if (sc.time.steps > 0) time["steps"] = sc.time.steps;
  time["integrator"] = scene_word(sc.time.integrator);
  time["allow_unstable_dt"] = sc.time.allow_unstable_dt;
  j["time"] = time;
  j["output"] = {{"history_every", sc.output.history_every},
                 {"fields_every", sc.output.fields_every},
                 {"fields", sc.output.fields},
                 {"progress_seconds", sc.output.progress_seconds}};
  j["checkpoint"] = {{"every_steps", sc.checkpoint.every_steps},
                     {"every_minutes", sc.checkpoint.every_minutes},
                     {"keep", sc.checkpoint.keep}};
  return j;
}

std::string scene_json_text(const Scene& scene) {
  return dump(scene_json(scene), 2) + "\n";
}

SceneJson parse_scene_json(const std::string& text, const std::string& source) {
  try {
    return SceneJson::parse(text);
  } catch (const SceneJson::exception& e) {
    throw InputError(source + ": expected the resolved scene as JSON: " + e.what());
  }
}

std::vector<SceneDifference> resolved_differences(const SceneJson& first, const SceneJson& second) {
  std::map<std::string, SceneJson> a, b;
  flatten(first, "", a);
  flatten(second, "", b);
  std::vector<SceneDifference> out;
  for (const auto& [key, value] : a) {
    auto it = b.find(key);
    if (it == b.end())
      out.push_back({key, value_text(value), "absent"});
    else if (!same_value(value, it->second))
      out.push_back({key, value_text(value), value_text(it->second)});
  }
  for (const auto& [key, value] : b)
    if (a.find(key) == a.end()) out.push_back({key, "absent", value_text(value)});
  std::sort(out.begin(), out.end(),
            [](const SceneDifference& x, const SceneDifference& y) { return x.key < y.key; });
  return out;
}

bool may_change_on_restart(const std::string& key) {
  const auto under = [&](const std::string& prefix) {
    return key == prefix || key.rfind(prefix + ".", 0) == 0;
  };
  return under("description") || under("output") || under("checkpoint") || under("time.end_time") ||
         under("time.steps");
}

std::vector<std::string> restart_conflicts(const SceneJson& written, const SceneJson& now) {
  std::vector<std::string> out;
  for (const SceneDifference& d : resolved_differences(written, now))
    if (!may_change_on_restart(d.key))
      out.push_back("key '" + d.key + "' is " + d.first + " there and " + d.second + " here");
  return out;
}

} // namespace icepd
