// JsonValue -> nlohmann::ordered_json (which keeps the keys in insertion order), serialised by
// nlohmann: the escaping and the number formatting are the library's.
#include "icepd/io/json.hpp"

#include <nlohmann/json.hpp>

#include <type_traits>

namespace icepd {

namespace {

nlohmann::ordered_json convert(const JsonValue& v) {
  return std::visit(
      [](const auto& x) -> nlohmann::ordered_json {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, JsonObject>) {
          nlohmann::ordered_json out = nlohmann::ordered_json::object();
          for (const auto& [key, value] : x) out[key] = convert(value);
          return out;
        } else if constexpr (std::is_same_v<T, JsonArray>) {
          nlohmann::ordered_json out = nlohmann::ordered_json::array();
          for (const auto& value : x) out.push_back(convert(value));
          return out;
        } else {
          return x; // null, bool, double (NaN and infinities are dumped as null), long, string
        }
      },
      v.value);
}

} // namespace

std::string to_json(const JsonValue& value, int indent) {
  return convert(value).dump(indent > 0 ? indent : -1, ' ', false,
                             nlohmann::ordered_json::error_handler_t::replace);
}

} // namespace icepd
