#include "icepd/run/run_state.hpp"

#include "icepd/core/petsc_check.hpp"

#include <utility>

namespace icepd {

RunState::RunState(const Scene& scene, const PointCloud& cloud, Domain& domain,
                   PrescribedMotion motion)
    : scene_(scene), cloud_(cloud), domain_(domain), motion_(std::move(motion)) {
  const long n = domain_.n_owned;
  density_.assign(static_cast<std::size_t>(n), 0.0);
  for (long i = 0; i < n; ++i) {
    const Body& b = scene_.bodies[domain_.body[i]];
    if (!b.rigid) density_[i] = scene_.material_of(b).density;
  }
  const MPI_Comm comm = domain_.comm;
  petsc_check(VecCreateMPI(comm, static_cast<PetscInt>(6 * n), PETSC_DECIDE, &X_), "VecCreateMPI");
  const PetscInt first = static_cast<PetscInt>(6 * domain_.petsc_first);
  petsc_check(ISCreateStride(comm, static_cast<PetscInt>(3 * n), first, 1, &is_u_),
              "ISCreateStride");
  petsc_check(ISCreateStride(comm, static_cast<PetscInt>(3 * n),
                             first + static_cast<PetscInt>(3 * n), 1, &is_v_),
              "ISCreateStride");
  u_ghost_ = std::make_unique<GhostField>(domain_, 3);
  set_initial_state();
}

RunState::~RunState() {
  restore();
  ISDestroy(&is_u_);
  ISDestroy(&is_v_);
  VecDestroy(&X_);
}

void RunState::set_initial_state() {
  Writable w(*this);
  for (long i = 0; i < domain_.n_owned; ++i) {
    const Body& b = scene_.bodies[domain_.body[i]];
    for (int c = 0; c < 3; ++c) {
      w.u[3 * i + c] = 0.0;
      w.v[3 * i + c] = b.rigid ? 0.0 : b.initial_velocity[c];
    }
    if (motion_.of_point[i] >= 0) {
      const Prescribed& p = motion_.groups[motion_.of_point[i]];
      for (int c = 0; c < 3; ++c) w.v[3 * i + c] = p.ramp_time > 0 ? 0.0 : p.velocity[c];
    }
  }
}

const double* RunState::displacement() const {
  if (!u_array_) {
    petsc_check(VecGetSubVector(X_, is_u_, &u_view_), "VecGetSubVector");
    petsc_check(VecGetArrayRead(u_view_, &u_array_), "VecGetArrayRead");
  }
  return u_array_;
}

const double* RunState::velocity() const {
  if (!v_array_) {
    petsc_check(VecGetSubVector(X_, is_v_, &v_view_), "VecGetSubVector");
    petsc_check(VecGetArrayRead(v_view_, &v_array_), "VecGetArrayRead");
  }
  return v_array_;
}

void RunState::restore() const {
  if (u_array_) {
    VecRestoreArrayRead(u_view_, &u_array_);
    VecRestoreSubVector(X_, is_u_, &u_view_);
    u_array_ = nullptr;
  }
  if (v_array_) {
    VecRestoreArrayRead(v_view_, &v_array_);
    VecRestoreSubVector(X_, is_v_, &v_view_);
    v_array_ = nullptr;
  }
}

RunState::Writable::Writable(RunState& state) : state_(state) {
  state_.restore();
  petsc_check(VecGetArray(state_.X_, &array_), "VecGetArray");
  u = array_;
  v = array_ + 3 * state_.n_owned();
}

RunState::Writable::~Writable() {
  VecRestoreArray(state_.X_, &array_);
}

double RunState::kinetic_energy() const {
  const double* v = velocity();
  double local = 0.0;
  for (long i = 0; i < domain_.n_owned; ++i) {
    if (scene_.bodies[domain_.body[i]].rigid) continue;
    const double* vi = v + 3 * i;
    local +=
        0.5 * density_[i] * domain_.volume[i] * (vi[0] * vi[0] + vi[1] * vi[1] + vi[2] * vi[2]);
  }
  restore();
  double total = 0.0;
  MPI_Allreduce(&local, &total, 1, MPI_DOUBLE, MPI_SUM, domain_.comm);
  return total;
}

void RunState::local_field(const std::string& name, const Terms& terms,
                           std::vector<double>& values) const {
  const long n = domain_.n_owned;
  if (name == "displacement" || name == "velocity") {
    const double* src = name == "displacement" ? displacement() : velocity();
    values.assign(src, src + 3 * n);
    restore();
  } else if (name == "damage") {
    domain_.damage(values);
  } else if (name == "body") {
    values.resize(static_cast<std::size_t>(n));
    for (long i = 0; i < n; ++i) values[i] = domain_.body[i];
  } else {
    for (const auto& t : terms)
      if (t->provides_field(name)) {
        t->point_field(name, values);
        return;
      }
    values.assign(static_cast<std::size_t>(n), 0.0); // no active term has it: zero field
  }
}

} // namespace icepd
