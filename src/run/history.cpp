#include "icepd/run/history.hpp"

namespace icepd {

TermColumns::TermColumns(const Terms& terms) : terms_(terms) {
  for (const auto& t : terms) {
    std::vector<Slot>& slots = slots_.emplace_back();
    for (const HistoryColumn& c : t->history_columns()) {
      Slot s;
      s.energy = c.kind != HistoryColumn::Kind::Count;
      s.stored = c.kind == HistoryColumn::Kind::StoredEnergy;
      std::vector<std::string>& names = s.energy ? energy_names_ : other_names_;
      s.index = 0;
      while (s.index < names.size() && names[s.index] != c.name) ++s.index;
      if (s.index == names.size()) names.push_back(c.name);
      slots.push_back(s);
    }
  }
}

TermColumns::Values TermColumns::values() const {
  Values v;
  v.energy.assign(energy_names_.size(), 0.0);
  v.other.assign(other_names_.size(), 0.0);
  // The first value of a column is taken as it is, later ones added: one term's column is its
  // value bit for bit (0.0 + x would turn -0.0 into 0.0).
  std::vector<char> seen_energy(v.energy.size(), 0), seen_other(v.other.size(), 0);
  char seen_stored = 0;
  const auto add = [](double& to, char& seen, double x) {
    to = seen ? to + x : x;
    seen = 1;
  };
  std::vector<double> mine;
  for (std::size_t k = 0; k < terms_.size(); ++k) {
    if (slots_[k].empty()) continue;
    mine.clear();
    terms_[k]->history_values(mine);
    for (std::size_t c = 0; c < slots_[k].size(); ++c) {
      const Slot& s = slots_[k][c];
      if (s.energy)
        add(v.energy[s.index], seen_energy[s.index], mine[c]);
      else
        add(v.other[s.index], seen_other[s.index], mine[c]);
      if (s.stored) add(v.stored_energy, seen_stored, mine[c]);
    }
  }
  return v;
}

double term_stored_energy(const Terms& terms) {
  return TermColumns(terms).values().stored_energy;
}

std::vector<double> HistoryRow::scalars() const {
  std::vector<double> s{time, step, kinetic_energy, strain_energy, damaged_fraction};
  s.insert(s.end(), terms.energy.begin(), terms.energy.end());
  s.insert(s.end(), {external_work, dissipated_energy, energy_balance_error});
  s.insert(s.end(), terms.other.begin(), terms.other.end());
  return s;
}

std::vector<double> HistoryRow::vectors() const {
  std::vector<double> v = force;
  v.insert(v.end(), pile_position.begin(), pile_position.end());
  return v;
}

HistoryWriter::Columns history_columns(const TermColumns& terms,
                                       const std::vector<std::string>& rigid_bodies) {
  HistoryWriter::Columns c;
  c.scalars = {"time", "step", "kinetic_energy", "strain_energy", "damaged_fraction"};
  c.scalars.insert(c.scalars.end(), terms.energy_names().begin(), terms.energy_names().end());
  c.scalars.insert(c.scalars.end(), {"external_work", "dissipated_energy", "energy_balance_error"});
  c.scalars.insert(c.scalars.end(), terms.other_names().begin(), terms.other_names().end());
  for (const std::string& b : rigid_bodies) c.vectors.push_back("force/" + b);
  for (const std::string& b : rigid_bodies) c.vectors.push_back("pile_position/" + b);
  // Units (docs/output-format.md): the terms' energy columns are J, their other columns
  // counts ("1"); step is stored as an integer.
  c.units = {{"time", "s"},
             {"step", "1"},
             {"kinetic_energy", "J"},
             {"strain_energy", "J"},
             {"damaged_fraction", "1"},
             {"external_work", "J"},
             {"dissipated_energy", "J"},
             {"energy_balance_error", "1"}};
  for (const std::string& n : terms.energy_names()) c.units[n] = "J";
  for (const std::string& n : terms.other_names()) c.units[n] = "1";
  for (const std::string& b : rigid_bodies) {
    c.units["force/" + b] = "N";
    c.units["pile_position/" + b] = "m";
  }
  c.integers = {"step"};
  return c;
}

} // namespace icepd
