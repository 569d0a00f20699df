#include "icepd/domain/ghost_field.hpp"

#include "icepd/core/petsc_check.hpp"

#include <cstdint>

namespace icepd {

GhostField::GhostField(const Domain& domain, int width) : width_(width), rows_(domain.n_local()) {
  // 8 spare doubles so the first row can start on a 64-byte boundary.
  storage_.assign(static_cast<std::size_t>(rows_ * width_) + 8, 0.0);
  const auto misalign = reinterpret_cast<std::uintptr_t>(storage_.data()) % 64;
  data_ = storage_.data() + (misalign ? (64 - misalign) / sizeof(double) : 0);
  petsc_size(domain.n_global, width_, "a ghosted vector of the points"); // PETSc's global size
  petsc_check(VecCreateGhostBlockWithArray(domain.comm, width_,
                                           static_cast<PetscInt>(width_ * domain.n_owned),
                                           PETSC_DECIDE, static_cast<PetscInt>(domain.n_ghost),
                                           domain.ghost_points().data(), data_, &vec_),
              "VecCreateGhostBlockWithArray");
}

GhostField::~GhostField() {
  VecDestroy(&vec_);
}

void GhostField::begin_exchange() {
  petsc_check(VecGhostUpdateBegin(vec_, INSERT_VALUES, SCATTER_FORWARD), "VecGhostUpdateBegin");
}

void GhostField::end_exchange() {
  petsc_check(VecGhostUpdateEnd(vec_, INSERT_VALUES, SCATTER_FORWARD), "VecGhostUpdateEnd");
}

} // namespace icepd
