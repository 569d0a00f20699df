// The stress-law registry: one row per StressMeasure (the scene's `stress:` value).
#include "icepd/models/correspondence/law.hpp"
#include "icepd/models/correspondence/law_paper.hpp"
#include "icepd/models/correspondence/law_svk.hpp"

#include <stdexcept>

namespace icepd::corr {

namespace {

struct Row {
  StressMeasure measure;
  const StressLaw* law;
};

// Add a law here (and its header beside law.hpp).
Row kStressLaws[] = {
    {StressMeasure::Paper, &paper::law},
    {StressMeasure::StVenantKirchhoff, &svk::law},
};

Row& row_of(StressMeasure measure) {
  for (Row& row : kStressLaws)
    if (row.measure == measure) return row;
  throw std::logic_error("correspondence: no stress law registered for this stress measure");
}

} // namespace

const StressLaw& stress_law(StressMeasure measure) {
  return *row_of(measure).law;
}

ScopedStressLaw::ScopedStressLaw(StressMeasure measure, const StressLaw& law)
    : measure_(measure), previous_(row_of(measure).law) {
  row_of(measure).law = &law;
}

ScopedStressLaw::~ScopedStressLaw() {
  row_of(measure_).law = previous_;
}

} // namespace icepd::corr
