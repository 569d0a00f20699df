// GhostField: a per-point field of `width` doubles over this rank's local points, owned rows
// first (local index order), then the ghost rows (Domain order). A term writes its owned rows
// and calls exchange() to fill the ghost rows from their owners; it never calls VecGhost*
// itself. The storage is 64-byte aligned (one cache line per 8-double row) and is the array of a
// ghosted PETSc Vec, so the exchange is PETSc's forward scatter (INSERT_VALUES) and the values
// are the owners' values, bit for bit.
//
//   GhostField theta(domain, 1);
//   for (i < n_owned) theta.data()[i] = ...;
//   theta.exchange();                 // or begin_exchange(); ...overlapped work...;
//   end_exchange(); const double* all = theta.data(); // owned + ghost rows
#pragma once

#include "icepd/domain/domain.hpp"

#include <petscvec.h>

#include <vector>

namespace icepd {

class GhostField {
public:
  GhostField(const Domain& domain, int width); // collective
  ~GhostField();
  GhostField(const GhostField&) = delete;
  GhostField& operator=(const GhostField&) = delete;

  int width() const { return width_; }
  long rows() const { return rows_; } // n_local
  double* data() { return data_; }
  const double* data() const { return data_; }

  void exchange() {
    begin_exchange();
    end_exchange();
  }
  void begin_exchange(); // collective
  void end_exchange();   // collective
  // The ghosted Vec whose array data() is (global form: the owned rows), for PETSc calls such
  // as VecCopy(solution, field.vec()).
  Vec vec() const { return vec_; }

private:
  int width_ = 0;
  long rows_ = 0;
  std::vector<double> storage_;
  double* data_ = nullptr;
  Vec vec_ = nullptr;
};

} // namespace icepd
