// The rows of history.h5, by name. Column order (tests and tools read these names):
//   time, step, kinetic_energy, strain_energy, damaged_fraction,
//   the terms' energy columns (e.g. contact_energy, rigid_body_work),
//   external_work, dissipated_energy, energy_balance_error,
//   the terms' other columns (e.g. unsupported_points);
//   vectors force/<body>, then pile_position/<body>, per rigid body.
// external_work is the work of all prescribed motions (rigid bodies and velocity BCs),
// docs/stability.md.
#pragma once

#include "icepd/io/history_writer.hpp"
#include "icepd/run/run_state.hpp"

#include <string>
#include <vector>

namespace icepd {

// The history columns the terms publish (ForceTerm::history_columns), merged by name.
class TermColumns {
public:
  explicit TermColumns(const Terms& terms);
  const std::vector<std::string>& energy_names() const { return energy_names_; }
  const std::vector<std::string>& other_names() const { return other_names_; }
  struct Values {
    std::vector<double> energy, other; // as the names
    double stored_energy = 0.0;        // sum of the StoredEnergy columns (J)
  };
  // Collective: every term's values after the last evaluation with energies.
  Values values() const;

private:
  struct Slot {
    bool energy = false; // which list
    std::size_t index = 0;
    bool stored = false;
  };
  const Terms& terms_;
  std::vector<std::vector<Slot>> slots_; // per term, per column it publishes
  std::vector<std::string> energy_names_, other_names_;
};

// Collective: the terms' stored energy (their StoredEnergy history columns, e.g. contact), the
// part of the energy balance's E beyond kinetic and strain energy (J).
double term_stored_energy(const Terms& terms);

struct HistoryRow {
  double time = 0.0, step = 0.0, kinetic_energy = 0.0, strain_energy = 0.0;
  double damaged_fraction = 0.0;
  TermColumns::Values terms;
  double external_work = 0.0, dissipated_energy = 0.0, energy_balance_error = 0.0;
  std::vector<double> force, pile_position; // 3 per rigid body

  std::vector<double> scalars() const; // in history_columns() order
  std::vector<double> vectors() const;
};

HistoryWriter::Columns history_columns(const TermColumns& terms,
                                       const std::vector<std::string>& rigid_bodies);

} // namespace icepd
