// Small scene texts shared by the C++ tests.
#pragma once

#include "icepd/scene/scene.hpp"

#include <string>

namespace icepd::test_scenes {

// A PMB box [0,lx]x[0,ly]x[0,lz] at spacing dx; extra YAML appended verbatim at top level
// must not repeat keys given here (time is given here: steps).
inline std::string pmb_box(double lx, double ly, double lz, double dx, double horizon_factor,
                           long steps, const std::string& failure = "{type: none}",
                           const std::string& time_extra = "") {
  return "name: test-box\n"
         "lattice: {spacing: " +
         std::to_string(dx) + ", horizon_factor: " + std::to_string(horizon_factor) +
         "}\n"
         "materials:\n"
         "  ice: {model: pmb, density: 900, youngs_modulus: 120e6, poisson_ratio: 0.25, "
         "failure: " +
         failure +
         "}\n"
         "bodies:\n"
         "  - {name: box, material: ice, shape: {type: box, min: [0, 0, 0], max: [" +
         std::to_string(lx) + ", " + std::to_string(ly) + ", " + std::to_string(lz) +
         "]}}\n"
         "time: {steps: " +
         std::to_string(steps) + time_extra +
         "}\n"
         "output: {progress_seconds: 1000}\n";
}

} // namespace icepd::test_scenes
