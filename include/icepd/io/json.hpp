// JSON documents written by icepd (run.json, guard.json).
#pragma once

#include <cstddef>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace icepd {

// JSON values for run.json and guard.json: objects keep their keys in the order given.
// to_json serialises with nlohmann::json (RFC 8259 escaping; numbers in the shortest form that
// reads back to the same double, integers exact; NaN and infinities as null; bytes that are not
// UTF-8 replaced by U+FFFD). indent <= 0: one line without spaces.
struct JsonValue;
using JsonObject = std::vector<std::pair<std::string, JsonValue>>;
using JsonArray = std::vector<JsonValue>;
struct JsonValue {
  std::variant<std::nullptr_t, bool, double, long, std::string, JsonObject, JsonArray> value;
  JsonValue() : value(nullptr) {}
  JsonValue(std::nullptr_t) : value(nullptr) {} // else nullptr would pick const char*
  JsonValue(bool b) : value(b) {}
  JsonValue(double d) : value(d) {}
  JsonValue(long l) : value(l) {}
  JsonValue(int i) : value(static_cast<long>(i)) {}
  JsonValue(const char* s) : value(std::string(s)) {}
  JsonValue(std::string s) : value(std::move(s)) {}
  JsonValue(JsonObject o) : value(std::move(o)) {}
  JsonValue(JsonArray a) : value(std::move(a)) {}
};
std::string to_json(const JsonValue& value, int indent = 2);

} // namespace icepd
