// Which scene a checkpoint may continue: the resolved scenes (scene_json.hpp) of the checkpoint
// and of this run, compared key by key with numbers by value; every differing key is named.
#include "checkpoint_internal.hpp"

#include "icepd/scene/scene_json.hpp"

#include <nlohmann/json.hpp>

namespace icepd {

std::string scene_difference(const CheckpointInfo& written, const Scene& scene) {
  // Both sides through the text, so they are normalised alike (invalid UTF-8 replaced).
  const SceneJson now = parse_scene_json(scene_json_text(scene), scene.source_path);
  SceneJson before;
  if (!written.scene_json.empty()) {
    before = parse_scene_json(written.scene_json,
                              "checkpoint '" + written.path + "' (attribute scene_json)");
  } else { // written before checkpoints held the resolved scene: resolve its YAML now
    const std::string source = "checkpoint '" + written.path + "' (attribute scene)";
    before = parse_scene_json(scene_json_text(parse_scene(written.scene_yaml, source)), source);
  }
  const std::vector<std::string> conflicts = restart_conflicts(before, now);
  std::string out;
  for (const std::string& c : conflicts) out += (out.empty() ? "" : "; ") + c;
  if (!out.empty())
    out += " (only description, time.end_time, time.steps, output.* and checkpoint.* may change "
           "on restart)";
  return out;
}

} // namespace icepd
