// The hand-written JSON emitter behind run.json and guard.json (ordered keys, %.17g numbers).
#include "icepd/io/json.hpp"

#include "xdmf.hpp"

#include <cmath>
#include <cstdio>
#include <type_traits>

namespace icepd {

namespace {

void json_string(std::string& out, const std::string& s) {
  out += '"';
  for (char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
    case '"':
      out += "\\\"";
      break;
    case '\\':
      out += "\\\\";
      break;
    case '\b':
      out += "\\b";
      break;
    case '\f':
      out += "\\f";
      break;
    case '\n':
      out += "\\n";
      break;
    case '\r':
      out += "\\r";
      break;
    case '\t':
      out += "\\t";
      break;
    default:
      if (c < 0x20 || c == 0x7f) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
        out += buf;
      } else {
        out += ch; // UTF-8 passes through unchanged
      }
    }
  }
  out += '"';
}

void json_emit(std::string& out, const JsonValue& v, int indent, int level) {
  auto newline = [&](int lvl) {
    if (indent <= 0) return;
    out += '\n';
    out.append(static_cast<std::size_t>(indent) * static_cast<std::size_t>(lvl), ' ');
  };
  std::visit(
      [&](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, std::nullptr_t>) {
          out += "null";
        } else if constexpr (std::is_same_v<T, bool>) {
          out += x ? "true" : "false";
        } else if constexpr (std::is_same_v<T, double>) {
          out += std::isfinite(x) ? format_double(x) : "null";
        } else if constexpr (std::is_same_v<T, long>) {
          out += std::to_string(x);
        } else if constexpr (std::is_same_v<T, std::string>) {
          json_string(out, x);
        } else if constexpr (std::is_same_v<T, JsonObject>) {
          if (x.empty()) {
            out += "{}";
            return;
          }
          out += '{';
          for (std::size_t i = 0; i < x.size(); ++i) {
            if (i > 0) out += ',';
            newline(level + 1);
            json_string(out, x[i].first);
            out += indent > 0 ? ": " : ":";
            json_emit(out, x[i].second, indent, level + 1);
          }
          newline(level);
          out += '}';
        } else if constexpr (std::is_same_v<T, JsonArray>) {
          if (x.empty()) {
            out += "[]";
            return;
          }
          out += '[';
          for (std::size_t i = 0; i < x.size(); ++i) {
            if (i > 0) out += ',';
            newline(level + 1);
            json_emit(out, x[i], indent, level + 1);
          }
          newline(level);
          out += ']';
        }
      },
      v.value);
}

} // namespace

std::string to_json(const JsonValue& value, int indent) {
  std::string out;
  json_emit(out, value, indent, 0);
  return out;
}
} // namespace icepd
