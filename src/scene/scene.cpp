// Scene parser: YAML text -> validated Scene. Every problem becomes an InputError whose what()
// is one line "FILE:LINE: key 'a.b': expected X, found Y" (docs/scene-format.md).
//
// Pipeline (parse_scene):
//   1. yaml-cpp parses the text (syntax errors keep the parser's line);
//   2. the node graph is deep-copied into a plain tree, recording the source line of every key
//      path and refusing cycles/alias bombs, non-scalar or dotted keys and duplicate keys;
//   3. --set overrides are applied to that tree;
//   4. the tree is validated into a Scene, reading lines from key_lines (so a value that came
//      from an override is reported at the line of the key it replaced, or without a line).
#include "icepd/scene/scene.hpp"

#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>

namespace icepd {

namespace {

// Replace anything that would break the one-line contract of InputError::what().
std::string one_line(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    if (c == '\n')
      out += "\\n";
    else if (c == '\r')
      out += "\\r";
    else if (c == '\t')
      out += ' ';
    else if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      out += '?';
    else
      out += c;
  }
  return out;
}

std::string format_error(const std::string& file, int line, const std::string& key,
                         const std::string& message) {
  std::string out = file.empty() ? std::string("<scene>") : file;
  if (line > 0) out += ":" + std::to_string(line);
  out += ": ";
  if (!key.empty()) out += "key '" + key + "': ";
  out += message;
  return one_line(out);
}

} // namespace

InputError::InputError(const std::string& file, int line, const std::string& key,
                       const std::string& message)
    : std::runtime_error(format_error(file, line, key, message)) {}

namespace {

constexpr int kMaxDepth = 32;            // real scenes nest ~6 levels; deeper = recursive alias
constexpr std::size_t kMaxNodes = 50000; // alias expansion bombs

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

int line_of_mark(const YAML::Mark& m) {
  return m.line >= 0 ? m.line + 1 : 0;
}

std::string num_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string quote(const std::string& s) {
  constexpr std::size_t kMax = 60;
  std::string shown = s.size() > kMax ? s.substr(0, kMax) + "..." : s;
  return "'" + one_line(shown) + "'";
}

bool is_quoted(const YAML::Node& n) {
  return n.Tag() == "!" || n.Tag() == "tag:yaml.org,2002:str";
}

std::string found(const YAML::Node& n) {
  switch (n.Type()) {
  case YAML::NodeType::Null:
    return "found no value";
  case YAML::NodeType::Scalar:
    return is_quoted(n) ? "found the quoted string " + quote(n.Scalar())
                        : "found " + quote(n.Scalar());
  case YAML::NodeType::Sequence:
    return "found a list of " + std::to_string(n.size()) +
           (n.size() == 1 ? " element" : " elements");
  case YAML::NodeType::Map:
    return "found a map";
  default:
    return "found nothing";
  }
}

std::string list_words(const std::vector<std::string>& words) {
  std::string out;
  for (std::size_t i = 0; i < words.size(); ++i) out += (i ? ", " : "") + words[i];
  return out;
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0u : 1u)});
      diag = up;
    }
  }
  return row[b.size()];
}

// ---------------------------------------------------------------------------------------------
// Number parsing (YAML core schema subset; NaN and infinities refused).

enum class Num { Ok, NotNumber, NotFinite };

Num parse_double(const YAML::Node& n, double& out) {
  if (!n.IsScalar() || is_quoted(n)) return Num::NotNumber;
  const std::string& tag = n.Tag();
  if (tag != "?" && tag != "tag:yaml.org,2002:float" && tag != "tag:yaml.org,2002:int")
    return Num::NotNumber;
  std::string_view s = n.Scalar();
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty() || s.front() == '+') return Num::NotNumber;
  std::string low(s);
  for (auto& c : low) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::string_view core = low;
  if (!core.empty() && core.front() == '-') core.remove_prefix(1);
  if (core == ".inf" || core == ".nan" || core == "inf" || core == "nan" || core == "infinity")
    return Num::NotFinite;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out, std::chars_format::general);
  if (ec == std::errc::result_out_of_range && ptr == end) return Num::NotFinite;
  if (ec != std::errc() || ptr != end) return Num::NotNumber;
  if (!std::isfinite(out)) return Num::NotFinite;
  return Num::Ok;
}

bool parse_long(const YAML::Node& n, long& out) {
  if (!n.IsScalar() || is_quoted(n)) return false;
  std::string_view s = n.Scalar();
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty() || s.front() == '+') return false;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

// ---------------------------------------------------------------------------------------------
// Error context: file name and the line of every key path.

struct Ctx {
  std::string file;
  std::map<std::string, int> lines;
  int root_line = 0;

  // Line of path; a key that is not in the tree (a missing key) is reported at its parent.
  int line_of(std::string path) const {
    for (;;) {
      auto it = lines.find(path);
      if (it != lines.end()) return it->second;
      auto dot = path.rfind('.');
      if (dot == std::string::npos) return root_line;
      path.resize(dot);
    }
  }
  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw InputError(file, line_of(path), path, msg);
  }
};

// ---------------------------------------------------------------------------------------------
// Step 2: copy the parsed graph into a plain tree, recording key lines.

class Copier {
public:
  Copier(const std::string& file, std::map<std::string, int>* lines) : file_(file), lines_(lines) {}

  YAML::Node copy(const YAML::Node& src, const std::string& path, int depth) {
    if (depth > kMaxDepth)
      throw InputError(file_, line_of_mark(src.Mark()), path,
                       "nesting deeper than " + std::to_string(kMaxDepth) +
                           " levels (a recursive alias?)");
    if (++count_ > kMaxNodes)
      throw InputError(file_, line_of_mark(src.Mark()), path,
                       "the scene expands to more than " + std::to_string(kMaxNodes) +
                           " YAML nodes (alias expansion?)");
    switch (src.Type()) {
    case YAML::NodeType::Scalar: {
      YAML::Node n(src.Scalar());
      n.SetTag(src.Tag());
      return n;
    }
    case YAML::NodeType::Sequence: {
      YAML::Node n(YAML::NodeType::Sequence);
      n.SetStyle(src.Style());
      for (std::size_t i = 0; i < src.size(); ++i) {
        const YAML::Node elem = src[i];
        std::string child = join(path, std::to_string(i));
        if (lines_) (*lines_)[child] = line_of_mark(elem.Mark());
        n.push_back(copy(elem, child, depth + 1));
      }
      return n;
    }
    case YAML::NodeType::Map: {
      YAML::Node n(YAML::NodeType::Map);
      n.SetStyle(src.Style());
      std::map<std::string, int> seen;
      for (auto it = src.begin(); it != src.end(); ++it) {
        const YAML::Node key = it->first;
        const int kline = line_of_mark(key.Mark());
        if (!key.IsScalar())
          throw InputError(file_, kline, path,
                           "map keys must be plain names, " + found(key) + " as a key");
        const std::string k = key.Scalar();
        if (k.empty() || k.find('.') != std::string::npos || k.find('=') != std::string::npos)
          throw InputError(file_, kline, path,
                           "map keys must be non-empty names without '.' or '=', found " +
                               quote(k));
        std::string child = join(path, k);
        auto [pos, inserted] = seen.emplace(k, kline);
        if (!inserted)
          throw InputError(file_, kline, child,
                           "duplicate key (first given on line " + std::to_string(pos->second) +
                               ")");
        if (lines_) (*lines_)[child] = kline;
        n[k] = copy(it->second, child, depth + 1);
      }
      return n;
    }
    default:
      return YAML::Node(YAML::NodeType::Null);
    }
  }

private:
  const std::string& file_;
  std::map<std::string, int>* lines_;
  std::size_t count_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Step 3: overrides.

std::string trim(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return std::string(s);
}

bool all_digits(const std::string& s) {
  return !s.empty() && s.size() < 10 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

[[noreturn]] void override_error(const std::string& file, const std::string& ov,
                                 const std::string& msg) {
  throw InputError((file.empty() ? std::string("<scene>") : file) + ": --set '" + one_line(ov) +
                   "': " + one_line(msg));
}

// Applies one override; returns its key path.
std::string apply_override(YAML::Node& root, const std::string& ov, const std::string& file) {
  auto fail = [&](const std::string& msg) { override_error(file, ov, msg); };
  auto eq = ov.find('=');
  if (eq == std::string::npos) fail("expected key.path=value (no '=' found)");
  const std::string path = trim(std::string_view(ov).substr(0, eq));
  const std::string text = ov.substr(eq + 1);
  std::vector<std::string> segs;
  {
    std::size_t start = 0;
    for (;;) {
      auto dot = path.find('.', start);
      segs.push_back(trim(std::string_view(path).substr(
          start, dot == std::string::npos ? std::string::npos : dot - start)));
      if (dot == std::string::npos) break;
      start = dot + 1;
    }
  }
  for (const auto& s : segs)
    if (s.empty()) fail("the key path '" + path + "' has an empty component");
  std::string canon;
  for (const auto& s : segs) canon = join(canon, s);

  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    fail("the value is not valid YAML: " + e.msg);
  }
  Copier copier(file, nullptr);
  value = copier.copy(value, canon, static_cast<int>(segs.size()));

  YAML::Node cur = root;
  std::string at; // path of cur
  for (std::size_t i = 0; i < segs.size(); ++i) {
    const std::string& seg = segs[i];
    const bool last = i + 1 == segs.size();
    const std::string where = at.empty() ? "the scene" : "'" + at + "'";
    if (cur.IsMap()) {
      YAML::Node next;
      bool have = false;
      for (auto it = cur.begin(); it != cur.end(); ++it)
        if (it->first.Scalar() == seg) {
          next.reset(it->second);
          have = true;
          break;
        }
      if (last) {
        if (have)
          next = value; // the tree is a private copy: no aliasing to worry about
        else
          cur[seg] = value;
        break;
      }
      if (!have) {
        std::string full = join(at, seg);
        fail("no key '" + seg + "' in " + where +
             " (to add a whole section, set it as a map: " + full + "={...})");
      }
      cur.reset(next);
    } else if (cur.IsSequence()) {
      if (!all_digits(seg))
        fail(where + " is a list; expected an element index, found '" + seg + "'");
      const std::size_t idx = std::stoul(seg);
      if (idx >= cur.size())
        fail("no list element " + seg + " in " + where + " (it has " + std::to_string(cur.size()) +
             (cur.size() == 1 ? " element)" : " elements)"));
      if (last) {
        cur[idx] = value;
        break;
      }
      YAML::Node next = cur[idx];
      cur.reset(next);
    } else {
      fail(where + " is a single value, not a map or list, so it has no '" + seg + "'");
    }
    at = join(at, seg);
  }
  return canon;
}

void collect_paths(const YAML::Node& n, const std::string& path, std::vector<std::string>& out) {
  if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it) {
      std::string child = join(path, it->first.Scalar());
      out.push_back(child);
      collect_paths(it->second, child, out);
    }
  } else if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) {
      std::string child = join(path, std::to_string(i));
      out.push_back(child);
      collect_paths(n[i], child, out);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Step 4: typed, validated access.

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

NumRule positive(const std::string& unit = "") {
  return {"a positive number" + (unit.empty() ? "" : " (" + unit + ")"),
          [](double v) { return v > 0; }};
}
NumRule non_negative(const std::string& unit = "") {
  return {"a number >= 0" + (unit.empty() ? "" : " (" + unit + ")"),
          [](double v) { return v >= 0; }};
}

double as_number(const Ctx& ctx, const YAML::Node& n, const std::string& path,
                 const NumRule& rule) {
  double v = 0;
  switch (parse_double(n, v)) {
  case Num::NotNumber:
    ctx.fail(path, "expected " + rule.expect + ", " + found(n));
  case Num::NotFinite:
    ctx.fail(path, "expected " + rule.expect + ", " + found(n) + " (not a finite number)");
  case Num::Ok:
    break;
  }
  if (!rule.ok(v)) ctx.fail(path, "expected " + rule.expect + ", " + found(n));
  return v;
}

long as_integer(const Ctx& ctx, const YAML::Node& n, const std::string& path, long min) {
  const std::string expect = "a whole number >= " + std::to_string(min);
  long v = 0;
  if (!parse_long(n, v) || v < min) ctx.fail(path, "expected " + expect + ", " + found(n));
  return v;
}

std::string as_string(const Ctx& ctx, const YAML::Node& n, const std::string& path,
                      bool non_empty) {
  if (!n.IsScalar()) ctx.fail(path, "expected a string, " + found(n));
  if (non_empty && n.Scalar().empty()) ctx.fail(path, "expected a non-empty string, found ''");
  return n.Scalar();
}

bool as_bool(const Ctx& ctx, const YAML::Node& n, const std::string& path) {
  if (n.IsScalar() && !is_quoted(n)) {
    const std::string& s = n.Scalar();
    if (s == "true" || s == "True" || s == "TRUE") return true;
    if (s == "false" || s == "False" || s == "FALSE") return false;
  }
  ctx.fail(path, "expected true or false, " + found(n));
}

template <class E>
E as_choice(const Ctx& ctx, const YAML::Node& n, const std::string& path, const Choices<E>& c) {
  if (n.IsScalar())
    for (const auto& [name, value] : c)
      if (n.Scalar() == name) return value;
  ctx.fail(path, "expected one of " + list_words(names_of(c)) + ", " + found(n));
}

Vec3 as_vec3(const Ctx& ctx, const YAML::Node& n, const std::string& path,
             const std::string& unit) {
  const std::string u = unit.empty() ? "" : " (" + unit + ")";
  if (!n.IsSequence() || n.size() != 3)
    ctx.fail(path, "expected a list of 3 numbers [x, y, z]" + u + ", " + found(n));
  Vec3 v{};
  NumRule any{"a number" + u, [](double) { return true; }};
  for (std::size_t i = 0; i < 3; ++i)
    v[i] = as_number(ctx, n[i], join(path, std::to_string(i)), any);
  return v;
}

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

const Choices<ModelKind> kModels{{"pmb", ModelKind::PMB},
                                 {"lps", ModelKind::LPS},
                                 {"correspondence", ModelKind::Correspondence}};
const Choices<InfluenceKind> kInfluence{{"constant", InfluenceKind::Constant},
                                        {"inverse", InfluenceKind::Inverse},
                                        {"gaussian", InfluenceKind::Gaussian}};
const Choices<StressMeasure> kStress{{"paper", StressMeasure::Paper},
                                     {"svk", StressMeasure::StVenantKirchhoff}};
const Choices<FailureKind> kFailure{{"none", FailureKind::None},
                                    {"critical_stretch", FailureKind::CriticalStretch},
                                    {"equivalent_strain", FailureKind::EquivalentStrain}};
const Choices<StabilizationKind> kStabilization{{"none", StabilizationKind::None},
                                                {"littlewood", StabilizationKind::Littlewood},
                                                {"silling2017", StabilizationKind::Silling2017},
                                                {"wan2019", StabilizationKind::Wan2019}};
const Choices<Integrator> kIntegrators{{"symplectic_euler", Integrator::SymplecticEuler},
                                       {"velocity_verlet", Integrator::VelocityVerlet}};
const Choices<ShapeKind> kShapes{{"box", ShapeKind::Box}, {"cylinder", ShapeKind::Cylinder}};
const Choices<int> kAxes{{"x", 0}, {"y", 1}, {"z", 2}};
const Choices<BoundaryKind> kBoundaryKinds{{"fixed", BoundaryKind::Fixed},
                                           {"velocity", BoundaryKind::Velocity}};
const Choices<RegionKind> kRegions{
    {"all", RegionKind::All}, {"box", RegionKind::Box}, {"edges", RegionKind::Edges}};
const Choices<int> kSides{{"xmin", XMin}, {"xmax", XMax}, {"ymin", YMin},
                          {"ymax", YMax}, {"zmin", ZMin}, {"zmax", ZMax}};
const Choices<PartitionMethod> kPartition{{"auto", PartitionMethod::Auto},
                                          {"points", PartitionMethod::Points},
                                          {"cells", PartitionMethod::Cells}};
const Choices<RigidRepresentation> kRepresentation{{"points", RigidRepresentation::Points},
                                                   {"analytic", RigidRepresentation::Analytic}};
const std::vector<std::string> kFieldNames{"displacement", "velocity", "damage", "von_mises_stress",
                                           "body"};

const char* kAxisName[3] = {"x", "y", "z"};

template <class E> std::string name_of(const Choices<E>& c, E v) {
  for (const auto& [name, value] : c)
    if (value == v) return name;
  return "?";
}

// Reads a box's min/max and checks max > min componentwise.
void read_box(const Ctx& ctx, const MapView& m, Vec3& lo, Vec3& hi) {
  lo = m.vec3("min", "m");
  hi = m.vec3("max", "m");
  for (int a = 0; a < 3; ++a)
    if (!(hi[a] > lo[a]))
      ctx.fail(m.sub("max"), std::string("expected max > min in every component, but max.") +
                                 kAxisName[a] + " = " + num_text(hi[a]) + " <= min." +
                                 kAxisName[a] + " = " + num_text(lo[a]) + " (m)");
}

Material read_material(const Ctx& ctx, const std::string& name, const YAML::Node& node,
                       const std::string& path) {
  MapView m(ctx, node, path, "a map describing material '" + name + "'");
  m.allow({"model", "density", "youngs_modulus", "poisson_ratio", "influence", "stress", "failure",
           "stabilization"});
  Material mat;
  mat.name = name;
  mat.model = m.choice("model", kModels);
  const bool corr = mat.model == ModelKind::Correspondence;
  const std::string model_name = name_of(kModels, mat.model);
  mat.density = m.number("density", positive("kg/m^3"));
  mat.youngs_modulus = m.number("youngs_modulus", positive("Pa"));
  NumRule nu{"a number with -1 < poisson_ratio < 0.5", [](double v) { return v > -1 && v < 0.5; }};
  if (mat.model == ModelKind::PMB)
    mat.poisson_ratio = m.number_or("poisson_ratio", 0.25, nu);
  else
    mat.poisson_ratio = m.number("poisson_ratio", nu);
  mat.influence = m.choice_or("influence", InfluenceKind::Constant, kInfluence);
  if (!corr)
    m.forbid("stress", "only valid for model correspondence (material '" + name + "' has model " +
                           model_name + ")");
  mat.stress = m.choice_or("stress", StressMeasure::Paper, kStress);

  if (m.has("failure")) {
    MapView f = m.map("failure", "a map {type: none | critical_stretch | equivalent_strain, ...}");
    f.allow({"type", "critical_stretch", "critical_equivalent_strain"});
    mat.failure.kind = f.choice("type", kFailure);
    if (mat.failure.kind == FailureKind::EquivalentStrain && !corr)
      ctx.fail(f.sub("type"), "failure type 'equivalent_strain' is only valid for model "
                              "correspondence (material '" +
                                  name + "' has model " + model_name + "; use critical_stretch)");
    const std::string t = name_of(kFailure, mat.failure.kind);
    if (mat.failure.kind != FailureKind::CriticalStretch)
      f.forbid("critical_stretch",
               "only valid with failure type critical_stretch (type is " + t + ")");
    if (mat.failure.kind != FailureKind::EquivalentStrain)
      f.forbid("critical_equivalent_strain",
               "only valid with failure type equivalent_strain (type is " + t + ")");
    if (mat.failure.kind == FailureKind::CriticalStretch)
      mat.failure.critical_stretch = f.number("critical_stretch", positive());
    if (mat.failure.kind == FailureKind::EquivalentStrain)
      mat.failure.critical_equivalent_strain = f.number("critical_equivalent_strain", positive());
  }

  if (m.has("stabilization")) {
    if (!corr)
      ctx.fail(m.sub("stabilization"), "only valid for model correspondence (material '" + name +
                                           "' has model " + model_name + ")");
    MapView s = m.map("stabilization",
                      "a map {type: none | littlewood | silling2017 | wan2019, coefficient: c}");
    s.allow({"type", "coefficient"});
    mat.stabilization.kind = s.choice("type", kStabilization);
    if (mat.stabilization.kind == StabilizationKind::None)
      s.forbid("coefficient", "not used with stabilization type none");
    else
      mat.stabilization.coefficient = s.number("coefficient", non_negative());
  }
  return mat;
}

Shape read_shape(const Ctx& ctx, const MapView& body) {
  MapView m = body.map("shape", "a map {type: box | cylinder, ...}");
  Shape s;
  s.kind = m.choice("type", kShapes);
  if (s.kind == ShapeKind::Box) {
    m.allow({"type", "min", "max"}, " for a box");
    read_box(ctx, m, s.min, s.max);
  } else {
    m.allow({"type", "base", "axis", "radius", "length"}, " for a cylinder");
    s.base = m.vec3("base", "m");
    s.axis = m.choice("axis", kAxes);
    s.radius = m.number("radius", positive("m"));
    s.length = m.number("length", positive("m"));
  }
  return s;
}

void bounds_of(const Shape& s, Vec3& lo, Vec3& hi) {
  if (s.kind == ShapeKind::Box) {
    lo = s.min;
    hi = s.max;
    return;
  }
  for (int a = 0; a < 3; ++a) {
    if (a == s.axis)
      lo[a] = s.base[a], hi[a] = s.base[a] + s.length;
    else
      lo[a] = s.base[a] - s.radius, hi[a] = s.base[a] + s.radius;
  }
}

Body read_body(const Ctx& ctx, const YAML::Node& node, const std::string& path) {
  MapView m(ctx, node, path, "a map describing a body {name, material | rigid, shape, ...}");
  m.allow({"name", "material", "rigid", "representation", "shape", "initial_velocity", "motion"});
  Body b;
  b.name = m.string("name");
  b.rigid = m.boolean_or("rigid", false);
  if (b.rigid) {
    m.forbid("material", "rigid bodies have no material (remove it, or set rigid: false)");
    m.forbid("initial_velocity", "only valid for deformable bodies (rigid bodies use motion)");
    b.representation = m.choice_or("representation", RigidRepresentation::Points, kRepresentation);
    if (m.has("motion")) {
      MapView mo = m.map("motion", "a map {velocity: [vx, vy, vz], ramp_time: t}");
      mo.allow({"velocity", "ramp_time"});
      b.motion.velocity = mo.vec3("velocity", "m/s");
      b.motion.ramp_time = mo.number_or("ramp_time", 0.0, non_negative("s"));
    }
  } else {
    m.forbid("representation", "only valid for rigid bodies (rigid: true)");
    m.forbid("motion", "only valid for rigid bodies (rigid: true); deformable bodies use "
                       "initial_velocity or boundaries");
    if (!m.has("material"))
      m.missing("material", "the name of a material (deformable bodies need one; rigid bodies "
                            "set rigid: true)");
    b.material = m.string("material");
    b.initial_velocity = m.vec3_or("initial_velocity", Vec3{}, "m/s");
  }
  b.shape = read_shape(ctx, m);
  return b;
}

Boundary read_boundary(const Ctx& ctx, const YAML::Node& node, const std::string& path,
                       const std::vector<Body>& bodies) {
  MapView m(ctx, node, path, "a map describing a boundary condition {name, body, type, region}");
  m.allow({"name", "body", "type", "velocity", "region"});
  Boundary bc;
  bc.name = m.string("name");
  bc.body = m.string("body");
  auto it =
      std::find_if(bodies.begin(), bodies.end(), [&](const Body& b) { return b.name == bc.body; });
  if (it == bodies.end()) {
    std::vector<std::string> names;
    for (const auto& b : bodies)
      if (!b.rigid) names.push_back(b.name);
    ctx.fail(m.sub("body"),
             "expected the name of a deformable body (" +
                 (names.empty() ? std::string("there are none") : "one of " + list_words(names)) +
                 "), found " + quote(bc.body) + ", which is not a body");
  }
  if (it->rigid)
    ctx.fail(m.sub("body"), "expected the name of a deformable body, found " + quote(bc.body) +
                                ", which is rigid (rigid bodies move by their motion)");
  bc.kind = m.choice("type", kBoundaryKinds);
  if (bc.kind == BoundaryKind::Velocity)
    bc.velocity = m.vec3("velocity", "m/s");
  else
    m.forbid("velocity", "not allowed for type fixed (use type velocity)");

  MapView r = m.map("region", "a map {type: all | box | edges, ...}");
  bc.region.kind = r.choice("type", kRegions);
  if (bc.region.kind == RegionKind::All) {
    r.allow({"type"}, " for region type all");
  } else if (bc.region.kind == RegionKind::Box) {
    r.allow({"type", "min", "max"}, " for region type box");
    read_box(ctx, r, bc.region.min, bc.region.max);
  } else {
    r.allow({"type", "sides", "layers"}, " for region type edges");
    const std::string sp = r.sub("sides");
    const std::string expect = "a non-empty list of sides from " + list_words(names_of(kSides));
    if (!r.has("sides")) r.missing("sides", expect);
    YAML::Node sides = r.at("sides");
    if (!sides.IsSequence() || sides.size() == 0)
      ctx.fail(sp, "expected " + expect + ", " + found(sides));
    for (std::size_t i = 0; i < sides.size(); ++i) {
      const std::string ep = join(sp, std::to_string(i));
      int side = as_choice(ctx, sides[i], ep, kSides);
      if (std::find(bc.region.sides.begin(), bc.region.sides.end(), side) != bc.region.sides.end())
        ctx.fail(ep, "side " + quote(sides[i].Scalar()) + " is listed twice");
      bc.region.sides.push_back(side);
    }
    if (!r.has("layers")) r.missing("layers", "a whole number >= 1");
    long layers = as_integer(ctx, r.at("layers"), r.sub("layers"), 1);
    if (layers > 1000000)
      ctx.fail(r.sub("layers"), "expected a whole number from 1 to 1000000, found " +
                                    quote(r.at("layers").Scalar()));
    bc.region.layers = static_cast<int>(layers);
  }
  return bc;
}

void validate(const Ctx& ctx, const YAML::Node& root, Scene& sc) {
  MapView top(ctx, root, "", "a map of scene keys (name, lattice, materials, bodies, time, ...)");
  top.allow({"name", "description", "domain", "lattice", "partition", "materials", "bodies",
             "boundaries", "contact", "time", "output", "checkpoint"});
  sc.name = top.string("name");
  // The name becomes the default output directory (out/<name>), so keep it a plain file name.
  const bool plain_name =
      std::isalnum(static_cast<unsigned char>(sc.name.front())) &&
      std::all_of(sc.name.begin(), sc.name.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.';
      });
  if (!plain_name)
    ctx.fail("name", "expected a name made of letters, digits, '-', '_' and '.' that starts with "
                     "a letter or digit (it names the output directory), found " +
                         quote(sc.name));
  sc.description = top.string_or("description", "");

  if (top.has("domain")) {
    MapView d = top.map("domain", "a map {min: [x, y, z], max: [x, y, z]}");
    d.allow({"min", "max"});
    read_box(ctx, d, sc.domain_min, sc.domain_max);
    sc.has_domain = true;
  }

  {
    MapView l = top.map("lattice", "a map {spacing: dx, horizon_factor: m}");
    l.allow({"spacing", "horizon_factor"});
    sc.spacing = l.number("spacing", positive("m"));
    sc.horizon_factor = l.number_or(
        "horizon_factor", 3.0,
        {"a number >= 1 (the horizon, horizon_factor * spacing, must be at least one spacing)",
         [](double v) { return v >= 1; }});
  }
  sc.partition = top.choice_or("partition", PartitionMethod::Auto, kPartition);

  if (top.has("materials")) {
    MapView mats = top.map("materials", "a map from material name to material");
    for (auto it = root["materials"].begin(); it != root["materials"].end(); ++it) {
      const std::string name = it->first.Scalar();
      sc.materials.push_back(read_material(ctx, name, it->second, mats.sub(name)));
    }
  }

  if (!top.has("bodies")) top.missing("bodies", "a non-empty list of bodies");
  const YAML::Node bodies = top.at("bodies");
  if (!bodies.IsSequence() || bodies.size() == 0)
    ctx.fail("bodies", "expected a non-empty list of bodies, " + found(bodies));
  bool any_rigid = false;
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const std::string bp = join("bodies", std::to_string(i));
    Body b = read_body(ctx, bodies[i], bp);
    for (std::size_t j = 0; j < sc.bodies.size(); ++j)
      if (sc.bodies[j].name == b.name)
        ctx.fail(join(bp, "name"), "duplicate body name " + quote(b.name) +
                                       " (already used by bodies." + std::to_string(j) + ")");
    if (!b.rigid) {
      auto mit = std::find_if(sc.materials.begin(), sc.materials.end(),
                              [&](const Material& m) { return m.name == b.material; });
      if (mit == sc.materials.end()) {
        std::vector<std::string> names;
        for (const auto& m : sc.materials) names.push_back(m.name);
        ctx.fail(
            join(bp, "material"),
            "expected the name of a material defined under 'materials' (" +
                (names.empty() ? std::string("none are defined") : "one of " + list_words(names)) +
                "), found " + quote(b.material));
      }
    }
    if (sc.has_domain) {
      Vec3 lo{}, hi{};
      bounds_of(b.shape, lo, hi);
      for (int a = 0; a < 3; ++a)
        if (lo[a] < sc.domain_min[a] || hi[a] > sc.domain_max[a])
          ctx.fail(join(bp, "shape"),
                   "body " + quote(b.name) + " extends outside the domain: its " + kAxisName[a] +
                       " range [" + num_text(lo[a]) + ", " + num_text(hi[a]) +
                       "] m is not inside the domain's [" + num_text(sc.domain_min[a]) + ", " +
                       num_text(sc.domain_max[a]) + "] m");
    }
    any_rigid = any_rigid || b.rigid;
    sc.bodies.push_back(std::move(b));
  }

  if (top.has("boundaries")) {
    const YAML::Node bcs = top.at("boundaries");
    if (!bcs.IsSequence())
      ctx.fail("boundaries", "expected a list of boundary conditions, " + found(bcs));
    for (std::size_t i = 0; i < bcs.size(); ++i) {
      const std::string bp = join("boundaries", std::to_string(i));
      Boundary bc = read_boundary(ctx, bcs[i], bp, sc.bodies);
      for (std::size_t j = 0; j < sc.boundaries.size(); ++j)
        if (sc.boundaries[j].name == bc.name)
          ctx.fail(join(bp, "name"), "duplicate boundary name " + quote(bc.name) +
                                         " (already used by boundaries." + std::to_string(j) + ")");
      sc.boundaries.push_back(std::move(bc));
    }
  }

  sc.contact.enabled = any_rigid;
  if (top.has("contact")) {
    MapView c =
        top.map("contact", "a map {enabled, stiffness_factor, radius_factor, damping_ratio}");
    c.allow({"enabled", "stiffness_factor", "radius_factor", "damping_ratio"});
    sc.contact.enabled = c.boolean_or("enabled", any_rigid);
    sc.contact.stiffness_factor = c.number_or("stiffness_factor", 5.0, positive());
    sc.contact.radius_factor = c.number_or("radius_factor", 0.5, positive());
    sc.contact.damping_ratio = c.number_or("damping_ratio", 0.0, non_negative());
  }

  {
    MapView t = top.map("time", "a map {dt, end_time and/or steps, ...}");
    t.allow({"dt", "safety_factor", "end_time", "steps", "integrator", "allow_unstable_dt"});
    if (t.has("dt")) {
      const YAML::Node dt = t.at("dt");
      if (dt.IsScalar() && dt.Scalar() == "auto") {
        sc.time.dt_auto = true;
      } else {
        sc.time.dt_auto = false;
        sc.time.dt = as_number(ctx, dt, t.sub("dt"),
                               {"'auto' or a positive number (s)", [](double v) { return v > 0; }});
      }
    }
    sc.time.safety_factor = t.number_or(
        "safety_factor", 0.8,
        {"a number with 0 < safety_factor <= 1", [](double v) { return v > 0 && v <= 1; }});
    if (!t.has("end_time") && !t.has("steps"))
      ctx.fail("time", "missing required key: give end_time (s) and/or steps (whole number)");
    sc.time.end_time = t.number_or("end_time", 0.0, positive("s"));
    sc.time.steps = t.integer_or("steps", 0, 1);
    sc.time.integrator = t.choice_or("integrator", Integrator::SymplecticEuler, kIntegrators);
    sc.time.allow_unstable_dt = t.boolean_or("allow_unstable_dt", false);
  }

  if (top.has("output")) {
    MapView o = top.map("output", "a map {history_every, fields_every, fields, progress_seconds}");
    o.allow({"history_every", "fields_every", "fields", "progress_seconds"});
    sc.output.history_every = o.integer_or("history_every", 1, 1);
    sc.output.fields_every = o.integer_or("fields_every", 0, 0);
    sc.output.progress_seconds = o.number_or("progress_seconds", 5.0, positive("s"));
    if (o.has("fields")) {
      const YAML::Node f = o.at("fields");
      const std::string fp = o.sub("fields");
      if (!f.IsSequence())
        ctx.fail(fp, "expected a list of field names from " + list_words(kFieldNames) + ", " +
                         found(f));
      sc.output.fields.clear();
      for (std::size_t i = 0; i < f.size(); ++i) {
        const std::string ep = join(fp, std::to_string(i));
        const YAML::Node e = f[i];
        if (!e.IsScalar() ||
            std::find(kFieldNames.begin(), kFieldNames.end(), e.Scalar()) == kFieldNames.end())
          ctx.fail(ep, "expected one of " + list_words(kFieldNames) + ", " + found(e));
        if (std::find(sc.output.fields.begin(), sc.output.fields.end(), e.Scalar()) !=
            sc.output.fields.end())
          ctx.fail(ep, "field " + quote(e.Scalar()) + " is listed twice");
        sc.output.fields.push_back(e.Scalar());
      }
    }
  }
  if (top.has("checkpoint")) {
    MapView c = top.map("checkpoint", "a map {every_steps, every_minutes, keep}");
    c.allow({"every_steps", "every_minutes", "keep"});
    sc.checkpoint.every_steps = c.integer_or("every_steps", 0, 0);
    sc.checkpoint.every_minutes = c.number_or("every_minutes", 0.0, non_negative("min"));
    sc.checkpoint.keep = c.integer_or("keep", 2, 1);
  }
}

// Records where each document starts and whether it is only an (implicit) null; builds nothing.
struct DocumentInfo {
  YAML::Mark start;
  int events = 0;
  bool lone_null = false;
};
class DocumentCounter : public YAML::EventHandler {
public:
  explicit DocumentCounter(std::vector<DocumentInfo>& docs) : docs_(docs) {}
  void OnDocumentStart(const YAML::Mark& mark) override { docs_.push_back({mark, 0, false}); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {
    event();
    if (docs_.back().events == 1) docs_.back().lone_null = true;
  }
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override { event(); }
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {
    event();
  }
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    event();
  }
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    event();
  }
  void OnMapEnd() override {}

private:
  void event() {
    if (docs_.empty()) docs_.push_back({});
    if (++docs_.back().events > 1) docs_.back().lone_null = false;
  }
  std::vector<DocumentInfo>& docs_;
};

// True when the text holds only whitespace, comments, directives and document markers.
bool content_line(std::string_view line) {
  const std::string l = trim(line);
  return !(l.empty() || l[0] == '#' || l[0] == '%' || l.rfind("---", 0) == 0 ||
           l.rfind("...", 0) == 0);
}
int first_content_line(const std::string& text) {
  std::istringstream in(text);
  int n = 0;
  for (std::string line; std::getline(in, line);) {
    ++n;
    if (content_line(line)) return n;
  }
  return 0;
}
bool is_blank(const std::string& text) {
  return first_content_line(text) == 0;
}

Scene parse_impl(const std::string& text, const std::string& file,
                 const std::vector<std::string>& overrides) {
  auto syntax_error = [&](const YAML::Exception& e) {
    std::string msg = "YAML syntax error: " + e.msg;
    if (e.mark.column >= 0) msg += " (column " + std::to_string(e.mark.column + 1) + ")";
    return InputError(file, line_of_mark(e.mark), "", msg);
  };
  // Count the documents first with an event handler that builds nothing: yaml-cpp 0.7's
  // LoadAll loops forever (allocating) on a stray ',' at block level, where the parser
  // returns the same empty document again and again without consuming input.
  std::vector<DocumentInfo> docs;
  try {
    std::istringstream in(text);
    YAML::Parser parser(in);
    DocumentCounter counter(docs);
    while (docs.size() < 64 && parser.HandleNextDocument(counter)) {
      if (docs.size() >= 2 && docs[docs.size() - 1].start.pos == docs[docs.size() - 2].start.pos)
        break; // no progress: the parser is stuck on a token it cannot place
    }
  } catch (const YAML::Exception& e) {
    throw syntax_error(e);
  }
  for (std::size_t i = 0; i < docs.size(); ++i) {
    const YAML::Mark& m = docs[i].start;
    const std::size_t pos = static_cast<std::size_t>(std::max(0, m.pos));
    const bool stuck = i > 0 && m.pos == docs[i - 1].start.pos;
    const bool stray_comma = docs[i].lone_null && pos < text.size() && text[pos] == ',';
    if (stuck || stray_comma)
      throw InputError(file, line_of_mark(m), "",
                       "YAML syntax error: unexpected " +
                           (pos < text.size() ? quote(text.substr(pos, 1)) : "end of text") +
                           " (column " + std::to_string(m.column + 1) + ")");
  }
  if (docs.size() >= 2)
    throw InputError(file, line_of_mark(docs[1].start), "",
                     "the file holds more than one YAML document ('---'); a scene is exactly one");
  YAML::Node doc;
  try {
    doc = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw syntax_error(e);
  }
  if (!doc.IsDefined() || doc.IsNull()) {
    if (is_blank(text))
      throw InputError(file, 0, "",
                       "the scene is empty (expected a YAML map with at least name, lattice, "
                       "bodies and time; see docs/scene-format.md)");
    throw InputError(file, first_content_line(text), "",
                     "expected a map of scene keys (name, lattice, materials, bodies, time, "
                     "...) at the top level, found no value (is the YAML malformed?)");
  }
  const YAML::Node& root = doc;

  Ctx ctx;
  ctx.file = file;
  ctx.root_line = std::max(1, line_of_mark(root.Mark()));
  if (!root.IsMap())
    ctx.fail("", "expected a map of scene keys (name, lattice, materials, bodies, time, ...) at "
                 "the top level, " +
                     found(root));

  std::map<std::string, int> original;
  Copier copier(file, &original);
  YAML::Node tree = copier.copy(root, "", 0);

  std::vector<std::string> overridden;
  for (const auto& ov : overrides) overridden.push_back(apply_override(tree, ov, file));

  std::vector<std::string> paths;
  collect_paths(tree, "", paths);
  for (const auto& p : paths) {
    int line = 0;
    bool covered = false;
    // The last override that covers p wins (later overrides replace earlier ones).
    for (auto it = overridden.rbegin(); it != overridden.rend(); ++it) {
      if (p == *it ||
          (p.size() > it->size() && p.compare(0, it->size(), *it) == 0 && p[it->size()] == '.')) {
        auto o = original.find(*it);
        line = o != original.end() ? o->second : 0;
        covered = true;
        break;
      }
    }
    if (!covered) {
      auto o = original.find(p);
      line = o != original.end() ? o->second : 0;
    }
    ctx.lines[p] = line;
  }

  Scene sc;
  sc.source_path = file;
  validate(ctx, tree, sc);
  sc.key_lines = ctx.lines;
  YAML::Emitter out;
  out << tree;
  sc.yaml_text = out.good() ? std::string(out.c_str()) + "\n" : std::string();
  return sc;
}

} // namespace

std::string scene_word(ModelKind v) {
  return name_of(kModels, v);
}
std::string scene_word(FailureKind v) {
  return name_of(kFailure, v);
}
std::string scene_word(InfluenceKind v) {
  return name_of(kInfluence, v);
}
std::string scene_word(StressMeasure v) {
  return name_of(kStress, v);
}
std::string scene_word(StabilizationKind v) {
  return name_of(kStabilization, v);
}
std::string scene_word(Integrator v) {
  return name_of(kIntegrators, v);
}
std::string scene_word(ShapeKind v) {
  return name_of(kShapes, v);
}
std::string scene_word(BoundaryKind v) {
  return name_of(kBoundaryKinds, v);
}
std::string scene_word(RegionKind v) {
  return name_of(kRegions, v);
}
std::string scene_word(PartitionMethod v) {
  return name_of(kPartition, v);
}
std::string scene_word(RigidRepresentation v) {
  return name_of(kRepresentation, v);
}
std::string axis_word(int axis) {
  return name_of(kAxes, axis);
}
std::string side_word(int side) {
  return name_of(kSides, side);
}

const Material& Scene::material_of(const Body& body) const {
  std::string key;
  for (std::size_t i = 0; i < bodies.size(); ++i)
    if (bodies[i].name == body.name) key = "bodies." + std::to_string(i) + ".material";
  if (body.rigid)
    fail(key.empty() ? "bodies" : key, "body '" + body.name + "' is rigid and has no material");
  for (const auto& m : materials)
    if (m.name == body.material) return m;
  fail(key.empty() ? "bodies" : key,
       "body '" + body.name + "' names material '" + body.material + "', which is not defined");
}

void Scene::fail(const std::string& key_path, const std::string& message) const {
  std::string p = key_path;
  int line = 0;
  for (;;) {
    auto it = key_lines.find(p);
    if (it != key_lines.end()) {
      line = it->second;
      break;
    }
    auto dot = p.rfind('.');
    if (dot == std::string::npos) break;
    p.resize(dot);
  }
  throw InputError(source_path, line, key_path, message);
}

Scene parse_scene(const std::string& text, const std::string& source_name,
                  const std::vector<std::string>& overrides) {
  try {
    return parse_impl(text, source_name, overrides);
  } catch (const InputError&) {
    throw;
  } catch (const YAML::Exception& e) {
    throw InputError(source_name, line_of_mark(e.mark), "", "cannot read the scene: " + e.msg);
  } catch (const std::exception& e) {
    throw InputError(source_name, 0, "", std::string("cannot read the scene: ") + e.what());
  }
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path + ": cannot read the scene file: it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    const int err = errno;
    throw InputError(path + ": cannot open the scene file: " +
                     (err ? std::string(std::strerror(err)) : std::string("unknown error")));
  }
  std::ostringstream buf;
  buf << in.rdbuf();
  if (in.bad()) throw InputError(path + ": cannot read the scene file: read error");
  return parse_scene(buf.str(), path, overrides);
}

} // namespace icepd
