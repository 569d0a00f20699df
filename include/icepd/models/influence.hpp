// Influence function w(|xi|) of the state-based models (LPS, correspondence): the weight of a
// bond of reference length `length` in a family of horizon `horizon`.
#pragma once

#include "icepd/scene/scene.hpp"

#include <cmath>

namespace icepd {

inline double influence(InfluenceKind kind, double length, double horizon) {
  switch (kind) {
  case InfluenceKind::Constant:
    return 1.0;
  case InfluenceKind::Inverse:
    return horizon / length;
  case InfluenceKind::Gaussian:
    return std::exp(-(length * length) / (horizon * horizon));
  }
  return 1.0;
}

} // namespace icepd
