// Restart: find the checkpoint (--restart FILE|latest), check it belongs to this scene, read it
// in scene-id order and scatter it to this run's owners (any rank count), and cut history.h5
// back to the checkpoint step. Layout: checkpoint_write.cpp.
#include "checkpoint_internal.hpp"

#include "icepd/core/collective.hpp"
#include "icepd/core/petsc_check.hpp"
#include "icepd/io/hdf5.hpp"
#include "icepd/io/history_writer.hpp"
#include "icepd/run/stability.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <stdexcept>

namespace icepd {

namespace {

// An open checkpoint whose format, version and completeness have been checked (collective).
class CheckpointFile {
public:
  CheckpointFile(MPI_Comm comm, const std::string& path)
      : path_(path),
        file_(h5::File::open_collective(comm, path, h5::Access::read_only, h5::Locking::off,
                                        "not an HDF5 file, or damaged")) {
    if (!file_.has_attribute("format") || read_attribute<std::string>("format") != kFormat)
      throw std::runtime_error("icepd: '" + path +
                               "' is not an icepd checkpoint (expected the "
                               "attribute format = \"" +
                               std::string(kFormat) + "\" on '/')");
    const auto version = read_attribute<std::int64_t>("format_version");
    if (version != kFormatVersion)
      throw std::runtime_error("icepd: checkpoint '" + path + "' has format version " +
                               std::to_string(version) + ", this icepd reads version " +
                               std::to_string(kFormatVersion));
    if (!file_.has_attribute("complete") || read_attribute<std::int64_t>("complete") != 1)
      throw std::runtime_error("icepd: checkpoint '" + path + "' is incomplete");
  }

  template <typename T> T read_attribute(const std::string& name) const {
    return file_.read_attribute<T>(name);
  }
  bool has_attribute(const std::string& name) const { return file_.has_attribute(name); }

  // Collective read of rows [first, first + count) of a (total, width) dataset.
  void read_rows(const std::string& name, hid_t mem_type, long total, int width, long first,
                 long count, void* data) const {
    const h5::Node dset = file_.open_dataset(name);
    const auto dims = dset.dims();
    const bool shape_ok =
        !dims.empty() && static_cast<long>(dims[0]) == total &&
        (width == 1 ? dims.size() == 1 : dims.size() == 2 && static_cast<int>(dims[1]) == width);
    if (!shape_ok)
      throw std::runtime_error("icepd: checkpoint '" + path_ + "': dataset /" + name +
                               " does not have " + std::to_string(total) + " rows of width " +
                               std::to_string(width));
    dset.read_rows(mem_type, first, count, data);
  }

  // A vector every rank holds identically (write_replicated), read whole by every rank; empty
  // if absent. Checkpoints written before these were datasets hold them as attributes of "/".
  std::vector<double> read_replicated(const std::string& name) const {
    if (file_.exists(name)) {
      const auto dims = file_.open_dataset(name).dims();
      std::vector<double> values(dims.size() == 1 ? static_cast<std::size_t>(dims[0]) : 0);
      const long n = static_cast<long>(values.size());
      read_rows(name, H5T_NATIVE_DOUBLE, n, 1, 0, n, values.data());
      return values;
    }
    if (!file_.has_attribute(name)) return {};
    return read_attribute<std::vector<double>>(name);
  }

private:
  std::string path_;
  h5::File file_;
};

// The distributed datasets with a checksum attribute, in the order partial_sum holds them.
constexpr const char* kSummed[] = {"ledger_trapezoid", "displacement", "velocity", "family_size",
                                   "bond_intact"};

std::string checksum_mismatch(const std::string& path, const std::string& dataset) {
  return "icepd: checkpoint '" + path + "': dataset /" + dataset +
         " does not match its checksum (attribute checksum:" + dataset +
         "): the file is damaged; restart from an earlier checkpoint";
}

} // namespace

long checkpoint_step_of(const std::string& file_name) {
  const std::string prefix = "checkpoint-", suffix = ".h5";
  if (file_name.size() <= prefix.size() + suffix.size() || file_name.rfind(prefix, 0) != 0 ||
      file_name.compare(file_name.size() - suffix.size(), suffix.size(), suffix) != 0)
    return -1;
  const std::string digits =
      file_name.substr(prefix.size(), file_name.size() - prefix.size() - suffix.size());
  if (digits.empty() || digits.size() > 15 ||
      digits.find_first_not_of("0123456789") != std::string::npos)
    return -1;
  return std::stol(digits);
}

std::string latest_checkpoint(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  long best = -1;
  std::string path;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const long step = checkpoint_step_of(it->path().filename().string());
    if (step > best && it->is_regular_file(ec)) {
      best = step;
      path = it->path().string();
    }
  }
  return path;
}

std::string resolve_restart(MPI_Comm comm, const std::string& argument,
                            const std::string& output_dir) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  std::string path, error;
  if (rank == 0) {
    std::error_code ec;
    if (argument == "latest") {
      path = latest_checkpoint(output_dir);
      if (path.empty())
        error = "icepd: --restart latest: no checkpoint (checkpoint-<step>.h5) in '" + output_dir +
                "'; give the checkpoint file, or the -o DIR of the run that wrote it";
    } else if (!std::filesystem::is_regular_file(argument, ec)) {
      path = argument;
      error = "icepd: --restart '" + argument + "': no such checkpoint file";
    } else {
      path = argument;
    }
  }
  throw_if_any<InputError>(comm, error);
  return broadcast_string(comm, path);
}

CheckpointInfo load_checkpoint(const CheckpointTarget& run, const std::string& path) {
  const MPI_Comm comm = run.state.domain().comm;
  Domain& d = run.state.domain();
  CheckpointInfo info;
  info.path = path;
  std::string error;
  std::vector<double> u, v, packed_nat, ledger_state, trapezoid_nat;
  std::vector<std::vector<double>> term_state; // per term, in run.terms order
  const long fam_max = max_family(d);
  const int words = words_for(fam_max);
  const int bs = 1 + words;
  std::vector<std::uint64_t> partial_sum(std::size(kSummed), 0); // this rank's rows
  std::vector<std::int64_t> stored_sum(std::size(kSummed), 0);
  std::vector<int> has_sum(std::size(kSummed), 0);
  try {
    const CheckpointFile f(comm, path);
    info.step = static_cast<long>(f.read_attribute<std::int64_t>("step"));
    info.time = f.read_attribute<double>("time");
    info.dt = f.read_attribute<double>("dt");
    info.history_rows = static_cast<long>(f.read_attribute<std::int64_t>("history_rows"));
    info.points = static_cast<long>(f.read_attribute<std::int64_t>("points"));
    info.bonds = static_cast<long>(f.read_attribute<std::int64_t>("bonds"));
    // A damaged or forged header must not reach the run (a NaN time, a negative step).
    if (info.step < 0 || !std::isfinite(info.time) || !std::isnormal(info.dt) || info.dt < 0 ||
        info.history_rows < 0 || info.points < 0 || info.bonds < 0) {
      char msg[256];
      std::snprintf(msg, sizeof msg,
                    "' has an invalid header (step %ld, time %.17g s, dt %.17g s, history_rows "
                    "%ld, points %ld, bonds %ld)",
                    info.step, info.time, info.dt, info.history_rows, info.points, info.bonds);
      throw std::runtime_error("icepd: checkpoint '" + path + msg);
    }
    info.scene_yaml = f.read_attribute<std::string>("scene");
    if (f.has_attribute("scene_json"))
      info.scene_json = f.read_attribute<std::string>("scene_json");
    const std::string diff = scene_difference(info, run.state.scene());
    if (!diff.empty())
      throw std::runtime_error("icepd: checkpoint '" + path +
                               "' was written for a different scene: " + diff);
    if (info.points != d.n_global)
      throw std::runtime_error("icepd: checkpoint '" + path + "' holds " +
                               std::to_string(info.points) + " points, this scene has " +
                               std::to_string(d.n_global));
    const long bonds_now = d.global_bonds();
    if (info.bonds != bonds_now)
      throw std::runtime_error("icepd: checkpoint '" + path + "' holds " +
                               std::to_string(info.bonds) + " bonds, this scene has " +
                               std::to_string(bonds_now));
    if (info.dt != run.dt) {
      char msg[160];
      std::snprintf(msg, sizeof msg, "' was written with dt = %.17g s, this run has dt = %.17g s",
                    info.dt, run.dt);
      throw std::runtime_error("icepd: checkpoint '" + path + msg + " (was -ts_dt given?)");
    }
    // Checksums: checkpoints written before they existed have none and are read unchecked.
    const auto verify_replicated = [&](const std::string& name, const std::vector<double>& x) {
      const std::string key = "checksum:" + name;
      if (!f.has_attribute(key)) return;
      const std::int64_t want = f.read_attribute<std::int64_t>(key);
      const std::int64_t got =
          checksum_attribute(row_checksum(x.data(), 0, static_cast<long>(x.size()), 8));
      if (want != got) throw std::runtime_error(checksum_mismatch(path, name));
    };
    for (const auto& term : run.terms) {
      term_state.push_back(f.read_replicated("term:" + term->name()));
      verify_replicated("term:" + term->name(), term_state.back());
    }
    // Checkpoints written before the ledger was saved lack both; its sums then restart at zero.
    ledger_state = f.read_replicated("ledger");
    verify_replicated("ledger", ledger_state);
    for (std::size_t k = 0; k < std::size(kSummed); ++k) {
      const std::string key = std::string("checksum:") + kSummed[k];
      has_sum[k] = f.has_attribute(key) ? 1 : 0;
      if (has_sum[k]) stored_sum[k] = f.read_attribute<std::int64_t>(key);
    }
    if (!ledger_state.empty()) {
      trapezoid_nat.resize(static_cast<std::size_t>(6 * d.natural_rows));
      f.read_rows("ledger_trapezoid", H5T_NATIVE_DOUBLE, d.n_global, 6, d.natural_first,
                  d.natural_rows, trapezoid_nat.data());
      partial_sum[0] = row_checksum(trapezoid_nat.data(), d.natural_first, d.natural_rows, 48);
    }
    u.resize(static_cast<std::size_t>(3 * d.natural_rows));
    v.resize(u.size());
    f.read_rows("displacement", H5T_NATIVE_DOUBLE, d.n_global, 3, d.natural_first, d.natural_rows,
                u.data());
    f.read_rows("velocity", H5T_NATIVE_DOUBLE, d.n_global, 3, d.natural_first, d.natural_rows,
                v.data());
    partial_sum[1] = row_checksum(u.data(), d.natural_first, d.natural_rows, 24);
    partial_sum[2] = row_checksum(v.data(), d.natural_first, d.natural_rows, 24);
    std::vector<std::int32_t> family(static_cast<std::size_t>(d.natural_rows));
    f.read_rows("family_size", H5T_NATIVE_INT32, d.n_global, 1, d.natural_first, d.natural_rows,
                family.data());
    partial_sum[3] = row_checksum(family.data(), d.natural_first, d.natural_rows, 4);
    long my_bonds = 0, bond_first = 0;
    for (std::int32_t n : family) my_bonds += n < 0 ? 0 : n;
    // Damaged family sizes would misplace the collective bond read: checked first, from
    // reduced values, so every rank throws or none does.
    long total_bonds = 0;
    MPI_Allreduce(&my_bonds, &total_bonds, 1, MPI_LONG, MPI_SUM, comm);
    const std::uint64_t family_sum = sum_checksums(comm, {partial_sum[3]})[0];
    if (has_sum[3] && checksum_attribute(family_sum) != stored_sum[3])
      throw std::runtime_error(checksum_mismatch(path, "family_size"));
    if (total_bonds != info.bonds)
      throw std::runtime_error("icepd: checkpoint '" + path + "': /family_size adds up to " +
                               std::to_string(total_bonds) + " bonds, the header says " +
                               std::to_string(info.bonds));
    MPI_Exscan(&my_bonds, &bond_first, 1, MPI_LONG, MPI_SUM, comm);
    if (run.state.domain().rank == 0) bond_first = 0;
    std::vector<std::uint8_t> intact(static_cast<std::size_t>(my_bonds));
    f.read_rows("bond_intact", H5T_NATIVE_UINT8, info.bonds, 1, bond_first, my_bonds,
                intact.data());
    partial_sum[4] = row_checksum(intact.data(), bond_first, my_bonds, 1);
    packed_nat.assign(static_cast<std::size_t>(bs * d.natural_rows), 0.0);
    long b = 0;
    for (long r = 0; r < d.natural_rows; ++r) {
      double* row = &packed_nat[static_cast<std::size_t>(bs * r)];
      const long n = family[static_cast<std::size_t>(r)];
      row[0] = static_cast<double>(n);
      if (n > fam_max) continue; // reported as a family-size mismatch below
      for (int w = 0; w < words; ++w) {
        std::uint64_t bits = 0;
        for (int k = 0; k < kBitsPerWord; ++k) {
          const long j = static_cast<long>(w) * kBitsPerWord + k;
          if (j < n && intact[static_cast<std::size_t>(b + j)]) bits |= 1ULL << k;
        }
        row[1 + w] = static_cast<double>(bits);
      }
      b += n;
    }
  } catch (const std::exception& e) {
    error = e.what();
  }
  throw_if_any<InputError>(comm, error); // a missing, damaged or foreign checkpoint is bad input
  const std::vector<std::uint64_t> sums = sum_checksums(comm, partial_sum);
  std::string damaged; // the same on every rank
  for (std::size_t k = 0; k < sums.size() && damaged.empty(); ++k)
    if (has_sum[k] && checksum_attribute(sums[k]) != stored_sum[k])
      damaged = checksum_mismatch(path, kSummed[k]);
  throw_if_any<InputError>(comm, damaged);

  // Scatter to the owners and check every family has the size it had when written.
  const std::vector<double> owned_u = d.owned_from_natural(u, 3);
  const std::vector<double> owned_v = d.owned_from_natural(v, 3);
  const std::vector<double> packed = d.owned_from_natural(packed_nat, bs);
  // ledger_state was read from the same file by every rank: all take the same branch.
  const std::vector<double> trapezoid =
      ledger_state.empty() ? std::vector<double>{} : d.owned_from_natural(trapezoid_nat, 6);
  std::string mismatch;
  for (long i = 0; i < d.n_owned && mismatch.empty(); ++i) {
    const long first = d.bond_offset[i], n = d.bond_offset[i + 1] - first;
    const double* row = &packed[static_cast<std::size_t>(bs * i)];
    if (static_cast<long>(row[0]) != n) {
      mismatch = "icepd: checkpoint '" + path + "': point " + std::to_string(d.scene_id[i]) +
                 " has " + std::to_string(static_cast<long>(row[0])) +
                 " bonds in the checkpoint and " + std::to_string(n) + " in this scene";
      break;
    }
    for (long k = 0; k < n; ++k) {
      const auto bits = static_cast<std::uint64_t>(row[1 + k / kBitsPerWord]);
      d.bond_intact[static_cast<std::size_t>(first + k)] =
          static_cast<std::uint8_t>((bits >> (k % kBitsPerWord)) & 1U);
    }
  }
  throw_if_any<InputError>(comm, mismatch);

  {
    RunState::Writable state(run.state);
    const std::size_t n3 = static_cast<std::size_t>(3 * d.n_owned);
    std::copy_n(owned_u.begin(), n3, state.u);
    std::copy_n(owned_v.begin(), n3, state.v);
  }
  TS ts = run.ts;
  petsc_check(TSSetStepNumber(ts, static_cast<PetscInt>(info.step)), "TSSetStepNumber");
  petsc_check(TSSetTime(ts, info.time), "TSSetTime");
  auto& terms = run.terms;
  for (std::size_t k = 0; k < terms.size(); ++k)
    if (!term_state[k].empty()) terms[k]->restore_checkpoint_state(term_state[k]);
  if (!ledger_state.empty()) {
    run.ledger.restore(ledger_state);
    run.ledger.restore_trapezoid_nodes(trapezoid);
  }
  for (auto& term : terms) term->on_restart(info.time);
  return info;
}

std::string restart_history_problem(const CheckpointInfo& info, const std::string& dir) {
  const std::string path = (std::filesystem::path(dir) / "history.h5").string();
  try {
    if (!std::filesystem::exists(path)) return ""; // reported by prepare_output_dir
    const h5::File f = h5::File::open(path, h5::Access::read_only);
    const h5::Node times = f.open_dataset("time");
    const auto dims = times.dims();
    const long rows = dims.empty() ? 0 : static_cast<long>(dims[0]);
    std::vector<double> t(static_cast<std::size_t>(rows));
    if (rows > 0) times.read_rows(H5T_NATIVE_DOUBLE, 0, rows, t.data());
    // The rule of HistoryWriter::truncate_after (NaN counts as later than any t).
    const double cut = info.time - 0.5 * info.dt;
    long kept = 0;
    while (kept < rows && t[static_cast<std::size_t>(kept)] <= cut) ++kept;
    if (kept != info.history_rows)
      return "icepd: history.h5 has " + std::to_string(kept) +
             " rows before t = " + std::to_string(info.time) + " s, the checkpoint '" + info.path +
             "' expects " + std::to_string(info.history_rows) +
             " (is this the output directory of the run that wrote it?); nothing was changed";
  } catch (const std::exception& e) {
    return std::string(e.what()) + " (restart refused; nothing was changed)";
  }
  return "";
}

std::string restart_fields_problem(const std::string& dir, long points) {
  const std::string path = (std::filesystem::path(dir) / "fields.h5").string();
  try {
    if (!std::filesystem::exists(path)) return ""; // reported by prepare_output_dir
    // What FieldWriter's append mode reads, read-only: the file, /position's shape and every
    // snapshot's metadata, so a damaged file is refused before anything is opened for writing.
    const h5::File f = h5::File::open(path, h5::Access::read_only);
    if (!f.exists("position"))
      return "icepd: '" + path +
             "' has no /position dataset: not the fields.h5 of an icepd run (restart refused; "
             "nothing was changed)";
    const auto dims = f.open_dataset("position").dims();
    if (dims.size() != 2 || static_cast<long>(dims[0]) != points || dims[1] != 3)
      return "icepd: '" + path + "': /position has " +
             (dims.empty() ? std::string("no rows") : std::to_string(dims[0]) + " rows") +
             ", this scene has " + std::to_string(points) +
             " points (restart refused; nothing was changed)";
    for (const std::string& name : f.links()) {
      if (name.rfind("step_", 0) != 0) continue;
      const h5::Node group = f.open_group(name);
      (void)group.read_attribute<std::int64_t>("step");
      (void)group.read_attribute<double>("time");
      for (const std::string& field : group.links())
        if (const h5::Node dset = group.try_open_dataset(field); dset.valid()) (void)dset.dims();
    }
  } catch (const std::exception& e) {
    return std::string(e.what()) + " (restart refused; nothing was changed)";
  }
  return "";
}

void restart_history(MPI_Comm comm, const CheckpointInfo& info, HistoryWriter& history) {
  const std::string& path = info.path;
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  // Rows sampled at or after the checkpoint step are dropped: the restarted run samples them
  // again (the checkpoint is taken before the step's sample).
  std::string error;
  try {
    const long kept = history.truncate_after(info.time - 0.5 * info.dt);
    if (rank == 0 && kept != info.history_rows)
      error = "icepd: history.h5 has " + std::to_string(kept) +
              " rows before t = " + std::to_string(info.time) + " s, the checkpoint '" + path +
              "' expects " + std::to_string(info.history_rows) +
              " (is this the output directory of the run that wrote it?)";
  } catch (const std::exception& e) {
    error = e.what();
  }
  throw_if_any<InputError>(comm, error);
  if (rank == 0) {
    std::printf("icepd: restarting from %s (step %ld, t = %.6g s)\n", path.c_str(), info.step,
                info.time);
    std::fflush(stdout);
  }
}
} // namespace icepd
