// Private header of the scene layer (src/scene/): the last part of step 4, the plain tree
// validated into a Scene.
#pragma once

#include "yaml_tree.hpp"

#include "icepd/scene/scene.hpp"

#include <yaml-cpp/yaml.h>

namespace icepd::scene_detail {

void validate(const Ctx& ctx, const YAML::Node& root, Scene& sc);

} // namespace icepd::scene_detail
