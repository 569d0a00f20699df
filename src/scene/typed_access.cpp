// Step 4 of the scene parse: typed, validated access (typed_access.hpp).
#include "typed_access.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <string_view>
#include <system_error>

namespace icepd::scene_detail {

namespace {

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

} // namespace

NumRule positive(const std::string& unit) {
  return {"a positive number" + (unit.empty() ? "" : " (" + unit + ")"),
          [](double v) { return v > 0; }};
}
NumRule non_negative(const std::string& unit) {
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

} // namespace icepd::scene_detail
