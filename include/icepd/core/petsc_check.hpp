// The one PETSc error check: every PETSc call's error code goes through petsc_check, which
// turns a non-zero code into an exception naming the call (PETSc has already printed its own
// error block to stderr by then).
#pragma once

#include <petscsys.h>

#include <stdexcept>
#include <string>

namespace icepd {

inline void petsc_check(PetscErrorCode code, const char* what) {
  if (code != 0)
    throw std::runtime_error(std::string("PETSc error ") + std::to_string(static_cast<int>(code)) +
                             " in " + what);
}

} // namespace icepd
