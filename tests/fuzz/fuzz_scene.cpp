// libFuzzer target: any byte string given to the scene parser either parses or throws
// InputError with a one-line message; no crash, hang, leak or undefined behaviour. A parsed
// scene's resolved JSON (scene.json) is itself a scene that resolves to the same JSON.
#include "icepd/scene/scene.hpp"
#include "icepd/scene/scene_json.hpp"

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const icepd::Scene scene = icepd::parse_scene(text, "fuzz.yaml");
    // A parsed scene must be re-parseable from its own effective text (stored with outputs).
    (void)icepd::parse_scene(scene.yaml_text, "fuzz-effective.yaml");
    const std::string json = icepd::scene_json_text(scene);
    // Invalid UTF-8 in a string is replaced by U+FFFD in the JSON, so only a scene without
    // one must round-trip exactly.
    if (json.find("\xEF\xBF\xBD") == std::string::npos &&
        icepd::scene_json_text(icepd::parse_scene(json, "fuzz-resolved.json")) != json)
      std::abort();
  } catch (const icepd::InputError& e) {
    const std::string message = e.what();
    if (message.find('\n') != std::string::npos) std::abort(); // errors are one line
  }
  return 0;
}
