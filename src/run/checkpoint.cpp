// Checkpoint/restart. A checkpoint is one HDF5 file written collectively over MPI-IO:
//   attributes on "/": format, format_version, step, time, dt, history_rows, points, bonds,
//                      max_family, scene (effective YAML), scene_hash, version, ranks, complete
//   /displacement (N,3), /velocity (N,3)   f64, scene-id order
//   /family_size (N,)                      i32, bonds of point p (scene-id order)
//   /bond_intact (B,)                      u8, each point's family in family order (families are
//                                          sorted by neighbour scene id), points in scene-id order
//   /ledger_trapezoid (N,6)                f64, the energy ledger's last trapezoid node (u, f V)
//                                          of each prescribed point (0 elsewhere), scene-id order
//   /ledger, /term:<name> (n,)             f64, the ledger's and the terms' state, identical on
//                                          every rank (per-rank running sums, rank_values.hpp,
//                                          and per-point values); attributes in older files
// Nothing depends on the partition, so any rank count can restart it. The file is written as
// checkpoint-<step>.h5.tmp, fsynced and renamed, so a kill never leaves a half-written file under
// the final name.
#include "icepd/run/checkpoint.hpp"

#include "icepd/core/petsc_check.hpp"
#include "icepd/core/timing.hpp"
#include "icepd/core/version.hpp"
#include "icepd/io/io.hpp"

#include <hdf5.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <unistd.h>

namespace icepd {

namespace {

constexpr const char* kFormat = "icepd-checkpoint";
constexpr long kFormatVersion = 1;
constexpr int kBitsPerWord = 48; // bond flags packed into doubles holding exact integers

// ---------------------------------------------------------------------------------------------
// Minimal HDF5 RAII and collective helpers.

class H5 {
public:
  using Closer = herr_t (*)(hid_t);
  H5() = default;
  H5(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~H5() { reset(); }
  H5(const H5&) = delete;
  H5& operator=(const H5&) = delete;
  H5(H5&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  H5& operator=(H5&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = -1;
    }
    return *this;
  }
  hid_t get() const { return id_; }
  void reset() {
    if (id_ >= 0 && closer_) closer_(id_);
    id_ = -1;
  }

private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

struct H5File {
  std::string path;
  H5 file, dxpl;

  hid_t ok(hid_t id, const std::string& what) const {
    if (id < 0)
      throw std::runtime_error("icepd: checkpoint '" + path + "': HDF5 could not " + what);
    return id;
  }
  void ok_status(herr_t status, const char* what) const {
    if (status < 0)
      throw std::runtime_error("icepd: checkpoint '" + path + "': HDF5 could not " + what);
  }

  static H5 fapl(MPI_Comm comm) {
    H5 p(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    H5Pset_fapl_mpio(p.get(), comm, MPI_INFO_NULL);
    H5Pset_file_locking(p.get(), 0, 1);
    H5Pset_all_coll_metadata_ops(p.get(), 1);
    H5Pset_coll_metadata_write(p.get(), 1);
    return p;
  }
  void make_dxpl() {
    dxpl = H5(H5Pcreate(H5P_DATASET_XFER), H5Pclose);
    H5Pset_dxpl_mpio(dxpl.get(), H5FD_MPIO_COLLECTIVE);
  }

  // Collective write of rows [first, first + count) of a (total, width) dataset.
  void write_rows(const std::string& name, hid_t file_type, hid_t mem_type, long total, int width,
                  long first, long count, const void* data) {
    const int rank = width == 1 ? 1 : 2;
    const hsize_t dims[2] = {static_cast<hsize_t>(total), static_cast<hsize_t>(width)};
    H5 space(H5Screate_simple(rank, dims, nullptr), H5Sclose);
    H5 dset(ok(H5Dcreate2(file.get(), name.c_str(), file_type, space.get(), H5P_DEFAULT,
                          H5P_DEFAULT, H5P_DEFAULT),
               "create dataset /" + name),
            H5Dclose);
    transfer(dset.get(), mem_type, width, first, count, const_cast<void*>(data), true, name);
  }

  // Collective read of rows [first, first + count); checks the dataset's shape.
  void read_rows(const std::string& name, hid_t mem_type, long total, int width, long first,
                 long count, void* data) {
    H5 dset(ok(H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT), "open dataset /" + name), H5Dclose);
    H5 space(ok(H5Dget_space(dset.get()), "get the dataspace of /" + name), H5Sclose);
    hsize_t dims[2] = {0, 0};
    const int rank = H5Sget_simple_extent_ndims(space.get());
    H5Sget_simple_extent_dims(space.get(), dims, nullptr);
    const bool shape_ok =
        static_cast<long>(dims[0]) == total &&
        (width == 1 ? rank == 1 : rank == 2 && static_cast<int>(dims[1]) == width);
    if (!shape_ok)
      throw std::runtime_error("icepd: checkpoint '" + path + "': dataset /" + name +
                               " does not have " + std::to_string(total) + " rows of width " +
                               std::to_string(width));
    transfer(dset.get(), mem_type, width, first, count, data, false, name);
  }

  void transfer(hid_t dset, hid_t mem_type, int width, long first, long count, void* data,
                bool write, const std::string& name) {
    const int rank = width == 1 ? 1 : 2;
    H5 fspace(ok(H5Dget_space(dset), "get the dataspace of /" + name), H5Sclose);
    const hsize_t start[2] = {static_cast<hsize_t>(first), 0};
    const hsize_t cnt[2] = {static_cast<hsize_t>(std::max(count, 1L)), static_cast<hsize_t>(width)};
    H5 mspace(H5Screate_simple(rank, cnt, nullptr), H5Sclose);
    if (count > 0) {
      ok_status(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, cnt, nullptr),
                "select rows");
    } else {
      H5Sselect_none(fspace.get());
      H5Sselect_none(mspace.get());
    }
    double dummy[3] = {0, 0, 0};
    void* buf = count > 0 ? data : dummy;
    if (write)
      ok_status(H5Dwrite(dset, mem_type, mspace.get(), fspace.get(), dxpl.get(), buf), "write");
    else
      ok_status(H5Dread(dset, mem_type, mspace.get(), fspace.get(), dxpl.get(), buf), "read");
  }

  template <typename T> void attr(const char* name, hid_t file_type, hid_t mem_type, T value) {
    H5 space(H5Screate(H5S_SCALAR), H5Sclose);
    H5 a(ok(H5Acreate2(file.get(), name, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
            std::string("create attribute ") + name),
         H5Aclose);
    ok_status(H5Awrite(a.get(), mem_type, &value), "write an attribute");
  }
  void attr_string(const char* name, const std::string& value) {
    H5 type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    H5 space(H5Screate(H5S_SCALAR), H5Sclose);
    H5 a(ok(H5Acreate2(file.get(), name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
            std::string("create attribute ") + name),
         H5Aclose);
    const char* text = value.c_str();
    ok_status(H5Awrite(a.get(), type.get(), &text), "write an attribute");
  }
  template <typename T> T read_attr(const char* name, hid_t mem_type) const {
    H5 a(ok(H5Aopen(file.get(), name, H5P_DEFAULT),
            std::string("open attribute ") + name + " (not an icepd checkpoint?)"),
         H5Aclose);
    T value{};
    ok_status(H5Aread(a.get(), mem_type, &value), "read an attribute");
    return value;
  }
  // A vector that every rank holds identically (the terms' and the ledger's running sums, which
  // can be one value per point): a 1-D dataset written by rank 0 alone, because attributes are
  // limited to 64 KiB (a 60,000-point plate's per-point state is 480 KB).
  void write_replicated(const char* name, const std::vector<double>& values, int rank) {
    const long n = static_cast<long>(values.size());
    write_rows(name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, n, 1, 0, rank == 0 ? n : 0, values.data());
  }
  // Empty if absent. Every rank reads the whole vector. Checkpoints written before these were
  // datasets hold them as attributes of "/".
  std::vector<double> read_replicated(const char* name) {
    if (H5Lexists(file.get(), name, H5P_DEFAULT) > 0) {
      H5 dset(ok(H5Dopen2(file.get(), name, H5P_DEFAULT), std::string("open dataset /") + name),
              H5Dclose);
      H5 space(ok(H5Dget_space(dset.get()), std::string("get the dataspace of /") + name),
               H5Sclose);
      const hssize_t n = H5Sget_simple_extent_npoints(space.get());
      std::vector<double> values(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
      read_rows(name, H5T_NATIVE_DOUBLE, static_cast<long>(values.size()), 1, 0,
                static_cast<long>(values.size()), values.data());
      return values;
    }
    if (H5Aexists(file.get(), name) <= 0) return {};
    H5 a(ok(H5Aopen(file.get(), name, H5P_DEFAULT), std::string("open attribute ") + name),
         H5Aclose);
    H5 space(H5Aget_space(a.get()), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    std::vector<double> values(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
    if (!values.empty())
      ok_status(H5Aread(a.get(), H5T_NATIVE_DOUBLE, values.data()), "read an attribute");
    return values;
  }
  std::string read_attr_string(const char* name) const {
    H5 a(ok(H5Aopen(file.get(), name, H5P_DEFAULT),
            std::string("open attribute ") + name + " (not an icepd checkpoint?)"),
         H5Aclose);
    H5 type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    char* text = nullptr;
    ok_status(H5Aread(a.get(), type.get(), &text), "read a string attribute");
    std::string out = text != nullptr ? text : "";
    H5free_memory(text);
    return out;
  }
};

// Every rank throws the lowest failing rank's message, so no rank is left in a collective.
void throw_if_any(MPI_Comm comm, const std::string& error, bool input_error = false) {
  int size = 1, rank = 0;
  MPI_Comm_size(comm, &size);
  MPI_Comm_rank(comm, &rank);
  const int mine = error.empty() ? size : rank;
  int owner = size;
  MPI_Allreduce(&mine, &owner, 1, MPI_INT, MPI_MIN, comm);
  if (owner == size) return;
  int len = rank == owner ? static_cast<int>(error.size()) : 0;
  MPI_Bcast(&len, 1, MPI_INT, owner, comm);
  std::string msg(static_cast<std::size_t>(len), '\0');
  if (rank == owner) msg = error;
  if (len > 0) MPI_Bcast(msg.data(), len, MPI_CHAR, owner, comm);
  if (input_error) throw InputError(msg);
  throw std::runtime_error(msg);
}

long max_family(const Domain& d) {
  long local = 0, global = 0;
  for (long i = 0; i < d.n_owned; ++i)
    local = std::max(local, d.bond_offset[i + 1] - d.bond_offset[i]);
  MPI_Allreduce(&local, &global, 1, MPI_LONG, MPI_MAX, d.comm);
  return global;
}

int words_for(long family) {
  return static_cast<int>((family + kBitsPerWord - 1) / kBitsPerWord);
}

// ---------------------------------------------------------------------------------------------
// Scene comparison: flatten the YAML tree to "path = value" lines.

void flatten(const YAML::Node& node, const std::string& path,
             std::map<std::string, std::string>& out) {
  if (node.IsMap()) {
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      flatten(kv.second, path.empty() ? key : path + "." + key, out);
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i)
      flatten(node[i], path + "." + std::to_string(i), out);
    if (node.size() == 0) out[path] = "[]";
  } else if (node.IsScalar()) {
    out[path] = node.Scalar();
  } else {
    out[path] = "~";
  }
}

bool may_change_on_restart(const std::string& key) {
  auto under = [&](const std::string& prefix) {
    return key == prefix || key.rfind(prefix + ".", 0) == 0;
  };
  return under("description") || under("output") || under("checkpoint") || under("time.end_time") ||
         under("time.steps");
}

std::map<std::string, std::string> essential_keys(const std::string& yaml) {
  std::map<std::string, std::string> all, kept;
  flatten(YAML::Load(yaml), "", all);
  for (const auto& [k, v] : all)
    if (!may_change_on_restart(k)) kept[k] = v;
  return kept;
}

std::string scene_hash(const std::string& yaml) {
  std::uint64_t h = 1469598103934665603ULL; // FNV-1a over the essential "key=value" lines
  for (const auto& [k, v] : essential_keys(yaml))
    for (unsigned char c : k + "=" + v + "\n") h = (h ^ c) * 1099511628211ULL;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// ---------------------------------------------------------------------------------------------
// Signals

volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_stop_signal(int sig) {
  g_signal = sig;
}

struct sigaction g_old_term, g_old_usr1;

PetscErrorCode post_step(TS ts) {
  PetscContainer holder = nullptr;
  PetscObjectQuery(reinterpret_cast<PetscObject>(ts), "icepd_checkpoint",
                   reinterpret_cast<PetscObject*>(&holder));
  if (holder == nullptr) return 0;
  void* p = nullptr;
  PetscContainerGetPointer(holder, &p);
  auto* schedule = static_cast<CheckpointSchedule*>(p);
  PetscInt step = 0;
  PetscReal time = 0.0;
  TSGetStepNumber(ts, &step);
  TSGetTime(ts, &time);
  try {
    schedule->after_step(step, time);
  } catch (const std::exception& e) {
    PetscPrintf(PETSC_COMM_SELF, "icepd: checkpoint failed: %s\n", e.what());
    return PETSC_ERR_LIB;
  }
  if (schedule->stopped()) TSSetConvergedReason(ts, TS_CONVERGED_USER);
  return 0;
}

std::string signal_name(int sig) {
  if (sig == SIGTERM) return "SIGTERM";
  if (sig == SIGUSR1) return "SIGUSR1";
  return "signal " + std::to_string(sig);
}

std::string shell_quote(const std::string& s) {
  const bool plain =
      !s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMN"
                                        "OPQRSTUVWXYZ0123456789_-./=:,+@%") == std::string::npos;
  if (plain) return s;
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

} // namespace

// =============================================================================================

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
  throw_if_any(comm, error, true);
  int len = static_cast<int>(path.size());
  MPI_Bcast(&len, 1, MPI_INT, 0, comm);
  path.resize(static_cast<std::size_t>(len));
  MPI_Bcast(path.data(), len, MPI_CHAR, 0, comm);
  return path;
}

std::string scene_difference(const std::string& written_scene_yaml, const Scene& scene) {
  const auto before = essential_keys(written_scene_yaml);
  const auto now = essential_keys(scene.yaml_text);
  auto b = before.begin();
  auto n = now.begin();
  const std::string rule = " (only description, time.end_time, time.steps, output.* and "
                           "checkpoint.* may change on restart)";
  while (b != before.end() || n != now.end()) {
    if (n == now.end() || (b != before.end() && b->first < n->first))
      return "key '" + b->first + "' is '" + b->second + "' there and absent here" + rule;
    if (b == before.end() || n->first < b->first)
      return "key '" + n->first + "' is '" + n->second + "' here and absent there" + rule;
    if (b->second != n->second)
      return "key '" + b->first + "' is '" + b->second + "' there and '" + n->second + "' here" +
             rule;
    ++b;
    ++n;
  }
  return "";
}

std::string write_checkpoint(const CheckpointTarget& run, const std::string& dir, long history_rows,
                             long keep) {
  namespace fs = std::filesystem;
  const MPI_Comm comm = run.state.domain().comm;
  const int rank = run.state.domain().rank;
  Domain& d = run.state.domain();
  TS ts = run.ts;
  PetscInt step = 0;
  PetscReal time = 0.0;
  petsc_check(TSGetStepNumber(ts, &step), "TSGetStepNumber");
  petsc_check(TSGetTime(ts, &time), "TSGetTime");
  MPI_Bcast(&history_rows, 1, MPI_LONG, 0, comm);

  char name[64];
  std::snprintf(name, sizeof name, "checkpoint-%08ld.h5", static_cast<long>(step));
  const std::string final_path = (fs::path(dir) / name).string();
  const std::string tmp_path = final_path + ".tmp";

  // Gather everything in natural order before touching the file.
  const std::vector<double> u = d.natural_block(run.state.displacement(), 3);
  run.state.restore();
  const std::vector<double> v = d.natural_block(run.state.velocity(), 3);
  run.state.restore();
  const long fam_max = max_family(d);
  const int words = words_for(fam_max);
  const int bs = 1 + words;
  std::vector<double> packed(static_cast<std::size_t>(bs * d.n_owned), 0.0);
  for (long i = 0; i < d.n_owned; ++i) {
    const long first = d.bond_offset[i], n = d.bond_offset[i + 1] - first;
    double* row = &packed[static_cast<std::size_t>(bs * i)];
    row[0] = static_cast<double>(n);
    for (int w = 0; w < words; ++w) {
      std::uint64_t bits = 0;
      for (int k = 0; k < kBitsPerWord; ++k) {
        const long b = static_cast<long>(w) * kBitsPerWord + k;
        if (b < n && d.bond_intact[static_cast<std::size_t>(first + b)]) bits |= 1ULL << k;
      }
      row[1 + w] = static_cast<double>(bits);
    }
  }
  const std::vector<double> nat = d.natural_block(packed.data(), bs);
  EnergyLedger& ledger = run.ledger;
  const std::vector<double> ledger_state = ledger.state(); // collective
  const std::vector<double> trapezoid = ledger.trapezoid_nodes();
  const std::vector<double> trapezoid_nat = d.natural_block(trapezoid.data(), 6);
  std::vector<std::int32_t> family(static_cast<std::size_t>(d.natural_rows));
  std::vector<std::uint8_t> intact;
  for (long r = 0; r < d.natural_rows; ++r) {
    const double* row = &nat[static_cast<std::size_t>(bs * r)];
    const long n = static_cast<long>(row[0]);
    family[static_cast<std::size_t>(r)] = static_cast<std::int32_t>(n);
    for (long b = 0; b < n; ++b) {
      const auto bits = static_cast<std::uint64_t>(row[1 + b / kBitsPerWord]);
      intact.push_back(static_cast<std::uint8_t>((bits >> (b % kBitsPerWord)) & 1U));
    }
  }
  long my_bonds = static_cast<long>(intact.size()), bond_first = 0, total_bonds = 0;
  MPI_Exscan(&my_bonds, &bond_first, 1, MPI_LONG, MPI_SUM, comm);
  if (rank == 0) bond_first = 0;
  MPI_Allreduce(&my_bonds, &total_bonds, 1, MPI_LONG, MPI_SUM, comm);

  std::string error;
  if (rank == 0) {
    std::error_code ec;
    fs::remove(tmp_path, ec); // a stale temporary from a killed writer
  }
  MPI_Barrier(comm);
  try {
    H5File f;
    f.path = tmp_path;
    H5 fapl = H5File::fapl(comm);
    f.file = H5(f.ok(H5Fcreate(tmp_path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()),
                     "create the file"),
                H5Fclose);
    f.make_dxpl();
    f.attr_string("format", kFormat);
    f.attr<std::int64_t>("format_version", H5T_STD_I64LE, H5T_NATIVE_INT64, kFormatVersion);
    f.attr<std::int64_t>("step", H5T_STD_I64LE, H5T_NATIVE_INT64, step);
    f.attr<double>("time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, time);
    f.attr<double>("dt", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, run.dt);
    f.attr<std::int64_t>("history_rows", H5T_STD_I64LE, H5T_NATIVE_INT64, history_rows);
    f.attr<std::int64_t>("points", H5T_STD_I64LE, H5T_NATIVE_INT64, d.n_global);
    f.attr<std::int64_t>("bonds", H5T_STD_I64LE, H5T_NATIVE_INT64, total_bonds);
    f.attr<std::int64_t>("ranks", H5T_STD_I64LE, H5T_NATIVE_INT64, run.state.domain().ranks);
    f.attr_string("scene", run.state.scene().yaml_text);
    f.attr_string("scene_hash", scene_hash(run.state.scene().yaml_text));
    f.attr_string("version", ICEPD_VERSION);
    for (const auto& term : run.terms) {
      const std::vector<double> values = term->checkpoint_state(); // collective
      if (!values.empty()) f.write_replicated(("term:" + term->name()).c_str(), values, rank);
    }
    f.write_replicated("ledger", ledger_state, rank);
    f.write_rows("ledger_trapezoid", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, d.n_global, 6,
                 d.natural_first, d.natural_rows, trapezoid_nat.data());
    f.write_rows("displacement", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, d.n_global, 3, d.natural_first,
                 d.natural_rows, u.data());
    f.write_rows("velocity", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, d.n_global, 3, d.natural_first,
                 d.natural_rows, v.data());
    f.write_rows("family_size", H5T_STD_I32LE, H5T_NATIVE_INT32, d.n_global, 1, d.natural_first,
                 d.natural_rows, family.data());
    f.write_rows("bond_intact", H5T_STD_U8LE, H5T_NATIVE_UINT8, total_bonds, 1, bond_first,
                 my_bonds, intact.data());
    // Written last: a file without it was not finished.
    f.attr<std::int64_t>("complete", H5T_STD_I64LE, H5T_NATIVE_INT64, 1);
    f.dxpl.reset();
    f.ok_status(H5Fclose(f.file.get()), "close the file");
    f.file = H5();
  } catch (const std::exception& e) {
    error = e.what();
  }
  throw_if_any(comm, error);

  if (rank == 0) {
    const int fd = ::open(tmp_path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 || ::fsync(fd) != 0)
      error = "icepd: cannot fsync '" + tmp_path + "': " + std::strerror(errno);
    if (fd >= 0) ::close(fd);
    // Test hook: stall between the finished temporary and the rename (to be killed there).
    if (const char* s = std::getenv("ICEPD_TEST_CHECKPOINT_STALL_AT");
        error.empty() && s != nullptr && std::atol(s) == step) {
      std::fprintf(stderr, "icepd-test: checkpoint stalled before rename at step %ld\n",
                   static_cast<long>(step));
      std::fflush(stderr);
      std::this_thread::sleep_for(std::chrono::seconds(600));
    }
    if (error.empty() && std::rename(tmp_path.c_str(), final_path.c_str()) != 0)
      error = "icepd: cannot rename '" + tmp_path + "': " + std::strerror(errno);
    if (error.empty()) {
      const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
      if (dfd >= 0) {
        ::fsync(dfd);
        ::close(dfd);
      }
      // Keep the newest `keep` checkpoints.
      std::vector<std::pair<long, fs::path>> all;
      std::error_code ec;
      for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const long s = checkpoint_step_of(it->path().filename().string());
        if (s >= 0) all.emplace_back(s, it->path());
      }
      std::sort(all.begin(), all.end());
      for (std::size_t k = 0; k + static_cast<std::size_t>(std::max(keep, 1L)) < all.size(); ++k)
        fs::remove(all[k].second, ec);
    }
  }
  throw_if_any(comm, error);
  return final_path;
}

CheckpointInfo load_checkpoint(const CheckpointTarget& run, const std::string& path) {
  const MPI_Comm comm = run.state.domain().comm;
  Domain& d = run.state.domain();
  CheckpointInfo info;
  info.path = path;
  std::string error;
  bool input_problem = true; // a missing, damaged or foreign checkpoint is bad input
  std::vector<double> u, v, packed_nat, ledger_state, trapezoid_nat;
  std::vector<std::vector<double>> term_state; // per term, in run.terms order
  const long fam_max = max_family(d);
  const int words = words_for(fam_max);
  const int bs = 1 + words;
  try {
    H5File f;
    f.path = path;
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    H5 fapl = H5File::fapl(comm);
    f.file = H5(f.ok(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()),
                     "open the file (not an HDF5 file, or damaged)"),
                H5Fclose);
    f.make_dxpl();
    if (f.read_attr_string("format") != kFormat)
      throw std::runtime_error("icepd: '" + path + "' is not an icepd checkpoint");
    const auto version = f.read_attr<std::int64_t>("format_version", H5T_NATIVE_INT64);
    if (version != kFormatVersion)
      throw std::runtime_error("icepd: checkpoint '" + path + "' has format version " +
                               std::to_string(version) + ", this icepd reads version " +
                               std::to_string(kFormatVersion));
    if (f.read_attr<std::int64_t>("complete", H5T_NATIVE_INT64) != 1)
      throw std::runtime_error("icepd: checkpoint '" + path + "' is incomplete");
    info.step = static_cast<long>(f.read_attr<std::int64_t>("step", H5T_NATIVE_INT64));
    info.time = f.read_attr<double>("time", H5T_NATIVE_DOUBLE);
    info.dt = f.read_attr<double>("dt", H5T_NATIVE_DOUBLE);
    info.history_rows =
        static_cast<long>(f.read_attr<std::int64_t>("history_rows", H5T_NATIVE_INT64));
    info.points = static_cast<long>(f.read_attr<std::int64_t>("points", H5T_NATIVE_INT64));
    info.bonds = static_cast<long>(f.read_attr<std::int64_t>("bonds", H5T_NATIVE_INT64));
    info.scene_yaml = f.read_attr_string("scene");
    const std::string diff = scene_difference(info.scene_yaml, run.state.scene());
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
    for (const auto& term : run.terms)
      term_state.push_back(f.read_replicated(("term:" + term->name()).c_str()));
    // Checkpoints written before the ledger was saved lack both; its sums then restart at zero.
    ledger_state = f.read_replicated("ledger");
    if (!ledger_state.empty()) {
      trapezoid_nat.resize(static_cast<std::size_t>(6 * d.natural_rows));
      f.read_rows("ledger_trapezoid", H5T_NATIVE_DOUBLE, d.n_global, 6, d.natural_first,
                  d.natural_rows, trapezoid_nat.data());
    }
    u.resize(static_cast<std::size_t>(3 * d.natural_rows));
    v.resize(u.size());
    f.read_rows("displacement", H5T_NATIVE_DOUBLE, d.n_global, 3, d.natural_first, d.natural_rows,
                u.data());
    f.read_rows("velocity", H5T_NATIVE_DOUBLE, d.n_global, 3, d.natural_first, d.natural_rows,
                v.data());
    std::vector<std::int32_t> family(static_cast<std::size_t>(d.natural_rows));
    f.read_rows("family_size", H5T_NATIVE_INT32, d.n_global, 1, d.natural_first, d.natural_rows,
                family.data());
    long my_bonds = 0, bond_first = 0;
    for (std::int32_t n : family) my_bonds += n;
    MPI_Exscan(&my_bonds, &bond_first, 1, MPI_LONG, MPI_SUM, comm);
    if (run.state.domain().rank == 0) bond_first = 0;
    std::vector<std::uint8_t> intact(static_cast<std::size_t>(my_bonds));
    f.read_rows("bond_intact", H5T_NATIVE_UINT8, info.bonds, 1, bond_first, my_bonds,
                intact.data());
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
  throw_if_any(comm, error, input_problem);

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
  throw_if_any(comm, mismatch, true);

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
  throw_if_any(comm, error, true);
  if (rank == 0) {
    std::printf("icepd: restarting from %s (step %ld, t = %.6g s)\n", path.c_str(), info.step,
                info.time);
    std::fflush(stdout);
  }
}

// =============================================================================================
// Signals and schedule

SignalFlag::SignalFlag() {
  g_signal = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGTERM, &sa, &g_old_term);
  sigaction(SIGUSR1, &sa, &g_old_usr1);
}

SignalFlag::~SignalFlag() {
  sigaction(SIGTERM, &g_old_term, nullptr);
  sigaction(SIGUSR1, &g_old_usr1, nullptr);
}

int SignalFlag::pending() {
  return static_cast<int>(g_signal);
}

void SignalFlag::clear() {
  g_signal = 0;
}

namespace {
std::unique_ptr<SignalFlag> g_flag; // one run at a time per process
}

CheckpointSchedule::CheckpointSchedule(const CheckpointTarget& run, const std::string& dir,
                                       HistoryWriter* history, bool quiet)
    : run_(run), dir_(dir), history_(history), quiet_(quiet) {
  last_wall_ = wall_seconds();
  if (const char* s = std::getenv("ICEPD_TEST_STALL_AT_STEP")) stall_step_ = std::atol(s);
  g_flag = std::make_unique<SignalFlag>();
  TS ts = run_.ts;
  PetscContainer holder;
  petsc_check(PetscContainerCreate(run_.state.domain().comm, &holder), "PetscContainerCreate");
  petsc_check(PetscContainerSetPointer(holder, this), "PetscContainerSetPointer");
  petsc_check(PetscObjectCompose(reinterpret_cast<PetscObject>(ts), "icepd_checkpoint",
                                 reinterpret_cast<PetscObject>(holder)),
              "PetscObjectCompose");
  PetscContainerDestroy(&holder);
  petsc_check(TSSetPostStep(ts, post_step), "TSSetPostStep");
}

CheckpointSchedule::~CheckpointSchedule() {
  TS ts = run_.ts;
  PetscObjectCompose(reinterpret_cast<PetscObject>(ts), "icepd_checkpoint", nullptr);
  TSSetPostStep(ts, nullptr);
  g_flag.reset();
}

void CheckpointSchedule::after_step(long step, double /*time*/) {
  if (step == stall_step_) {
    // Test hook: hang here (after step `step`, before its sample) until killed.
    if (run_.state.domain().rank == 0) {
      std::fprintf(stderr, "icepd-test: stalled at step %ld\n", step);
      std::fflush(stderr);
    }
    // Until killed, or until a stop signal arrives (then carry on as a signalled run would).
    for (int k = 0; k < 60000 && SignalFlag::pending() == 0; ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const CheckpointSettings& cs = run_.state.scene().checkpoint;
  const MPI_Comm comm = run_.state.domain().comm;
  // Every rank must take the same decision: the signal may reach the ranks at different steps,
  // and the wall clock is rank 0's.
  int local[2] = {SignalFlag::pending(), 0};
  if (run_.state.domain().rank == 0 && cs.every_minutes > 0 &&
      wall_seconds() - last_wall_ >= 60.0 * cs.every_minutes)
    local[1] = 1;
  int global[2] = {0, 0};
  MPI_Allreduce(local, global, 2, MPI_INT, MPI_MAX, comm);
  const bool by_steps = cs.every_steps > 0 && step % cs.every_steps == 0;
  if (!by_steps && global[0] == 0 && global[1] == 0) return;

  if (history_) history_->flush(); // rows up to this step are on disk before the checkpoint
  const long rows = history_ ? history_->rows() : 0;
  const double t0 = wall_seconds();
  last_path_ = write_checkpoint(run_, dir_, rows, cs.keep);
  last_wall_ = wall_seconds();
  if (!quiet_ && run_.state.domain().rank == 0) {
    std::printf("icepd: checkpoint %s (step %ld, %.2f s)\n", last_path_.c_str(), step,
                last_wall_ - t0);
    std::fflush(stdout);
  }
  if (global[0] != 0) {
    stopped_ = true;
    stop_signal_ = global[0];
    SignalFlag::clear();
  }
}

std::string continue_command(int argc, char** argv, const std::string& output_dir) {
  std::string cmd = shell_quote(argc > 0 ? argv[0] : "icepd");
  bool has_output = false;
  for (int k = 1; k < argc; ++k) {
    const std::string a = argv[k];
    if (a == "--overwrite") continue;
    if (a == "--restart") {
      ++k;
      continue;
    }
    if (a.rfind("--restart=", 0) == 0) continue;
    if (a == "-o" || a == "--output") has_output = true;
    cmd += " " + shell_quote(a);
  }
  if (!has_output) cmd += " -o " + shell_quote(output_dir);
  return cmd + " --restart latest";
}

std::string describe_stop(int sig) {
  return signal_name(sig);
}

} // namespace icepd
