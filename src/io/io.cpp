// Output module: history.h5 (rank 0, serial HDF5 driver, chunked and extendable), fields.h5
// (parallel HDF5 over MPI-IO, collective hyperslab writes) with its XDMF description, and the
// JSON writer used for run.json. Every HDF5 failure becomes one std::runtime_error that names the
// file and the HDF5 object; HDF5's own error printing is switched off.
#include "icepd/io/io.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <sys/stat.h>
#include <unistd.h>

namespace icepd {

namespace {

// ---------------------------------------------------------------------------------------------
// HDF5 helpers

// Owning hid_t with the matching close function; move-only.
class Hid {
public:
  using Closer = herr_t (*)(hid_t);
  Hid() = default;
  Hid(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Hid() { reset(); }
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  Hid(Hid&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = -1; }
  Hid& operator=(Hid&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = other.id_;
      closer_ = other.closer_;
      other.id_ = -1;
    }
    return *this;
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset() {
    if (id_ >= 0 && closer_ != nullptr) closer_(id_);
    id_ = -1;
  }

private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

void quiet_hdf5() {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

// The innermost entry of the current HDF5 error stack ("file exists", "unable to lock file", ...).
std::string hdf5_detail() {
  struct Found {
    std::string text;
  } found;
  auto walk = [](unsigned n, const H5E_error2_t* err, void* data) -> herr_t {
    auto* f = static_cast<Found*>(data);
    if (n == 0 && err != nullptr) {
      std::string text = err->desc != nullptr ? err->desc : "";
      char minor[256] = {0};
      if (H5Eget_msg(err->min_num, nullptr, minor, sizeof minor) > 0 && minor[0] != '\0') {
        text += text.empty() ? minor : std::string(" (") + minor + ")";
      }
      f->text = text;
    }
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &found);
  return found.text;
}

[[noreturn]] void h5_fail(const std::string& file, const std::string& object,
                          const std::string& what) {
  std::string msg = "icepd: HDF5 could not " + what + " '" + object + "' in '" + file + "'";
  const std::string detail = hdf5_detail();
  if (!detail.empty()) msg += ": " + detail;
  throw std::runtime_error(msg);
}

hid_t check_id(hid_t id, const std::string& file, const std::string& object,
               const std::string& what) {
  if (id < 0) h5_fail(file, object, what);
  return id;
}

void check(herr_t status, const std::string& file, const std::string& object,
           const std::string& what) {
  if (status < 0) h5_fail(file, object, what);
}

Hid make_plist(hid_t cls) {
  return Hid(H5Pcreate(cls), H5Pclose);
}

Hid simple_space(int rank, const hsize_t* dims, const hsize_t* maxdims = nullptr) {
  return Hid(H5Screate_simple(rank, dims, maxdims), H5Sclose);
}

Hid vlen_string_type() {
  Hid type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  return type;
}

// Does every component of a '/'-separated path exist below loc?
bool path_exists(hid_t loc, const std::string& path) {
  std::size_t pos = 0;
  while (true) {
    const std::size_t slash = path.find('/', pos);
    const std::string prefix = path.substr(0, slash);
    if (!prefix.empty() && H5Lexists(loc, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
    pos = slash + 1;
  }
}

void delete_attribute_if_present(hid_t obj, const std::string& name, const std::string& file,
                                 const std::string& object) {
  const htri_t exists = H5Aexists(obj, name.c_str());
  check(exists, file, object + "@" + name, "query attribute");
  if (exists > 0) check(H5Adelete(obj, name.c_str()), file, object + "@" + name, "delete");
}

// Scalar variable-length UTF-8 string attribute (no 64 KiB object-header limit for the text).
void write_string_attribute(hid_t obj, const std::string& name, const std::string& value,
                            const std::string& file, const std::string& object) {
  const std::string where = object + "@" + name;
  delete_attribute_if_present(obj, name, file, object);
  Hid type = vlen_string_type();
  Hid space(H5Screate(H5S_SCALAR), H5Sclose);
  Hid attr(
      check_id(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
               file, where, "create attribute"),
      H5Aclose);
  const char* text = value.c_str();
  check(H5Awrite(attr.get(), type.get(), &text), file, where, "write attribute");
}

// 1-D array of variable-length UTF-8 strings.
void write_string_array_attribute(hid_t obj, const std::string& name,
                                  const std::vector<std::string>& values, const std::string& file,
                                  const std::string& object) {
  const std::string where = object + "@" + name;
  delete_attribute_if_present(obj, name, file, object);
  Hid type = vlen_string_type();
  const hsize_t n = values.size();
  Hid space = values.empty() ? Hid(H5Screate(H5S_NULL), H5Sclose) : simple_space(1, &n);
  Hid attr(
      check_id(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
               file, where, "create attribute"),
      H5Aclose);
  if (values.empty()) return;
  std::vector<const char*> ptrs;
  ptrs.reserve(values.size());
  for (const auto& v : values) ptrs.push_back(v.c_str());
  check(H5Awrite(attr.get(), type.get(), ptrs.data()), file, where, "write attribute");
}

template <typename T>
void write_numeric_attribute(hid_t obj, const std::string& name, hid_t file_type, hid_t mem_type,
                             T value, const std::string& file, const std::string& object) {
  const std::string where = object + "@" + name;
  delete_attribute_if_present(obj, name, file, object);
  Hid space(H5Screate(H5S_SCALAR), H5Sclose);
  Hid attr(check_id(H5Acreate2(obj, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                    file, where, "create attribute"),
           H5Aclose);
  check(H5Awrite(attr.get(), mem_type, &value), file, where, "write attribute");
}

template <typename T>
T read_numeric_attribute(hid_t obj, const std::string& name, hid_t mem_type,
                         const std::string& file, const std::string& object) {
  const std::string where = object + "@" + name;
  Hid attr(check_id(H5Aopen(obj, name.c_str(), H5P_DEFAULT), file, where, "open attribute"),
           H5Aclose);
  T value{};
  check(H5Aread(attr.get(), mem_type, &value), file, where, "read attribute");
  return value;
}

std::vector<hsize_t> dataset_dims(hid_t dset, const std::string& file, const std::string& object) {
  Hid space(check_id(H5Dget_space(dset), file, object, "get the dataspace of"), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) h5_fail(file, object, "get the rank of");
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

bool file_exists(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0;
}

// Collective: every rank throws the message rank 0 (or any rank) produced, so a failure on one
// rank cannot leave the others waiting in the next collective call.
void throw_if_any(MPI_Comm comm, const std::string& local_error) {
  int size = 1;
  MPI_Comm_size(comm, &size);
  if (size == 1) {
    if (!local_error.empty()) throw std::runtime_error(local_error);
    return;
  }
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  // Lowest rank with an error wins.
  const int mine = local_error.empty() ? size : rank;
  int owner = size;
  MPI_Allreduce(&mine, &owner, 1, MPI_INT, MPI_MIN, comm);
  if (owner == size) return;
  int len = rank == owner ? static_cast<int>(local_error.size()) : 0;
  MPI_Bcast(&len, 1, MPI_INT, owner, comm);
  std::string msg(static_cast<std::size_t>(len), '\0');
  if (rank == owner) msg = local_error;
  if (len > 0) MPI_Bcast(msg.data(), len, MPI_CHAR, owner, comm);
  throw std::runtime_error(msg);
}

std::string step_group_name(long step) {
  char name[64];
  std::snprintf(name, sizeof name, "step_%08ld", step);
  return name;
}

std::string format_double(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 17);
  return std::string(buf, res.ptr);
}

std::string xml_escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
    case '&':
      out += "&amp;";
      break;
    case '<':
      out += "&lt;";
      break;
    case '>':
      out += "&gt;";
      break;
    case '"':
      out += "&quot;";
      break;
    case '\'':
      out += "&apos;";
      break;
    default:
      out += c;
    }
  }
  return out;
}

} // namespace

// =============================================================================================
// HistoryWriter

struct HistoryWriter::Impl {
  std::string path;
  bool root = false;
  Columns columns;
  int flush_every = 16;
  long written = 0; // rows on disk
  long pending = 0; // rows buffered in memory
  int time_column = -1;
  std::vector<std::vector<double>> scalar_buffer; // per scalar column, pending values
  std::vector<std::vector<double>> vector_buffer; // per vector column, 3 * pending values
  // Declaration order matters: datasets are closed before the file.
  Hid file;
  std::vector<Hid> scalar_sets;
  std::vector<Hid> vector_sets;

  static constexpr hsize_t chunk_rows = 1024;

  void create_datasets();
  void open_datasets();
  void write_attributes(const std::map<std::string, std::string>& attributes);
  void write_pending();
  void set_rows(long n);
  std::vector<std::pair<hid_t, std::string>> all_sets() const {
    std::vector<std::pair<hid_t, std::string>> sets;
    for (std::size_t i = 0; i < scalar_sets.size(); ++i)
      sets.emplace_back(scalar_sets[i].get(), columns.scalars[i]);
    for (std::size_t i = 0; i < vector_sets.size(); ++i)
      sets.emplace_back(vector_sets[i].get(), columns.vectors[i]);
    return sets;
  }
};

void HistoryWriter::Impl::create_datasets() {
  Hid lcpl = make_plist(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  auto create = [&](const std::string& name, int width) {
    const int rank = width == 1 ? 1 : 2;
    const hsize_t dims[2] = {0, static_cast<hsize_t>(width)};
    const hsize_t maxdims[2] = {H5S_UNLIMITED, static_cast<hsize_t>(width)};
    const hsize_t chunk[2] = {chunk_rows, static_cast<hsize_t>(width)};
    Hid space = simple_space(rank, dims, maxdims);
    Hid dcpl = make_plist(H5P_DATASET_CREATE);
    check(H5Pset_chunk(dcpl.get(), rank, chunk), path, name, "set chunking for");
    return Hid(check_id(H5Dcreate2(file.get(), name.c_str(), H5T_IEEE_F64LE, space.get(),
                                   lcpl.get(), dcpl.get(), H5P_DEFAULT),
                        path, name, "create dataset"),
               H5Dclose);
  };
  for (const auto& name : columns.scalars) scalar_sets.push_back(create(name, 1));
  for (const auto& name : columns.vectors) vector_sets.push_back(create(name, 3));
}

void HistoryWriter::Impl::open_datasets() {
  long min_rows = -1;
  long max_rows = -1;
  auto open = [&](const std::string& name, int width) {
    if (!path_exists(file.get(), name)) {
      throw std::runtime_error("icepd: history file '" + path + "' has no column '" + name +
                               "' (mode \"append\" needs the same columns as the original run)");
    }
    Hid dset(check_id(H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT), path, name, "open dataset"),
             H5Dclose);
    const auto dims = dataset_dims(dset.get(), path, name);
    const bool ok = width == 1 ? dims.size() == 1 : (dims.size() == 2 && dims[1] == 3);
    if (!ok) {
      throw std::runtime_error("icepd: history file '" + path + "': column '" + name +
                               "' has the wrong shape (expected " +
                               (width == 1 ? std::string("(n,)") : std::string("(n,3)")) + ")");
    }
    const long n = static_cast<long>(dims[0]);
    min_rows = min_rows < 0 ? n : std::min(min_rows, n);
    max_rows = std::max(max_rows, n);
    return dset;
  };
  for (const auto& name : columns.scalars) scalar_sets.push_back(open(name, 1));
  for (const auto& name : columns.vectors) vector_sets.push_back(open(name, 3));
  written = std::max(min_rows, 0L);
  // A run killed in the middle of a flush can leave columns of different lengths: keep the
  // rows that every column has.
  if (max_rows != min_rows) set_rows(written);
}

void HistoryWriter::Impl::write_attributes(const std::map<std::string, std::string>& attributes) {
  for (const auto& [name, value] : attributes) {
    write_string_attribute(file.get(), name, value, path, "/");
  }
}

void HistoryWriter::Impl::set_rows(long n) {
  for (const auto& [dset, name] : all_sets()) {
    auto dims = dataset_dims(dset, path, name);
    dims[0] = static_cast<hsize_t>(n);
    check(H5Dset_extent(dset, dims.data()), path, name, "resize dataset");
  }
}

void HistoryWriter::Impl::write_pending() {
  if (pending == 0) return;
  const long new_rows = written + pending;
  // Extend every column first, then write, so a failure leaves no column longer than the rest
  // with garbage (the fill value) in it unless the write itself fails.
  set_rows(new_rows);
  auto write = [&](hid_t dset, const std::string& name, int width, const std::vector<double>& buf) {
    const int rank = width == 1 ? 1 : 2;
    const hsize_t start[2] = {static_cast<hsize_t>(written), 0};
    const hsize_t count[2] = {static_cast<hsize_t>(pending), static_cast<hsize_t>(width)};
    Hid fspace(check_id(H5Dget_space(dset), path, name, "get the dataspace of"), H5Sclose);
    check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, count, nullptr), path,
          name, "select rows of");
    Hid mspace = simple_space(rank, count);
    check(H5Dwrite(dset, H5T_NATIVE_DOUBLE, mspace.get(), fspace.get(), H5P_DEFAULT, buf.data()),
          path, name, "write rows to");
  };
  for (std::size_t i = 0; i < scalar_sets.size(); ++i)
    write(scalar_sets[i].get(), columns.scalars[i], 1, scalar_buffer[i]);
  for (std::size_t i = 0; i < vector_sets.size(); ++i)
    write(vector_sets[i].get(), columns.vectors[i], 3, vector_buffer[i]);
  written = new_rows;
  pending = 0;
  for (auto& b : scalar_buffer) b.clear();
  for (auto& b : vector_buffer) b.clear();
  check(H5Fflush(file.get(), H5F_SCOPE_LOCAL), path, "/", "flush");
}

HistoryWriter::HistoryWriter(MPI_Comm comm, const std::string& path, const Columns& columns,
                             const std::map<std::string, std::string>& string_attributes,
                             const std::string& mode, int flush_every)
    : impl_(std::make_unique<Impl>()) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  Impl& s = *impl_;
  s.path = path;
  s.root = rank == 0;
  s.columns = columns;
  s.flush_every = std::max(flush_every, 1);
  std::string error;
  if (s.root) {
    try {
      quiet_hdf5();
      if (mode != "create" && mode != "append") {
        throw std::runtime_error("icepd: history file '" + path + "': unknown mode '" + mode +
                                 "' (expected \"create\" or \"append\")");
      }
      {
        std::vector<std::string> all = columns.scalars;
        all.insert(all.end(), columns.vectors.begin(), columns.vectors.end());
        std::vector<std::string> sorted = all;
        std::sort(sorted.begin(), sorted.end());
        for (std::size_t i = 0; i < sorted.size(); ++i) {
          if (sorted[i].empty() || (i > 0 && sorted[i] == sorted[i - 1])) {
            throw std::runtime_error("icepd: history file '" + path +
                                     "': column names must be unique and non-empty ('" + sorted[i] +
                                     "')");
          }
        }
      }
      for (std::size_t i = 0; i < columns.scalars.size(); ++i) {
        if (columns.scalars[i] == "time") s.time_column = static_cast<int>(i);
      }
      Hid fapl = make_plist(H5P_FILE_ACCESS);
      // Keep HDF5's file locking, but do not fail on file systems that cannot lock.
      H5Pset_file_locking(fapl.get(), 1, 1);
      if (mode == "create") {
        // H5F_ACC_EXCL: an existing file (ours or anything else) is never truncated.
        const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.get());
        if (f < 0) {
          if (file_exists(path)) {
            throw std::runtime_error("icepd: history file '" + path +
                                     "' already exists; mode \"create\" never overwrites (use "
                                     "a new output directory, or restart to append)");
          }
          h5_fail(path, "/", "create file");
        }
        s.file = Hid(f, H5Fclose);
        s.create_datasets();
      } else {
        if (!file_exists(path)) {
          throw std::runtime_error("icepd: history file '" + path +
                                   "' does not exist (mode \"append\" reopens an existing file)");
        }
        s.file =
            Hid(check_id(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()), path, "/", "open file"),
                H5Fclose);
        s.open_datasets();
      }
      s.write_attributes(string_attributes);
      s.scalar_buffer.resize(columns.scalars.size());
      s.vector_buffer.resize(columns.vectors.size());
      check(H5Fflush(s.file.get(), H5F_SCOPE_LOCAL), path, "/", "flush");
    } catch (const std::exception& e) {
      error = e.what();
      s.scalar_sets.clear();
      s.vector_sets.clear();
      s.file.reset();
    }
  }
  throw_if_any(comm, error);
}

HistoryWriter::~HistoryWriter() {
  if (!impl_ || !impl_->root) return;
  try {
    impl_->write_pending();
  } catch (...) {
    // Never throw from a destructor; rows that could not be written are lost.
  }
  impl_->scalar_sets.clear();
  impl_->vector_sets.clear();
  impl_->file.reset();
}

void HistoryWriter::append(const std::vector<double>& scalars, const std::vector<double>& vectors) {
  Impl& s = *impl_;
  if (!s.root) return;
  if (!s.file.valid()) throw std::runtime_error("icepd: history file '" + s.path + "' is closed");
  if (scalars.size() != s.columns.scalars.size() ||
      vectors.size() != 3 * s.columns.vectors.size()) {
    throw std::runtime_error("icepd: history file '" + s.path + "': append got " +
                             std::to_string(scalars.size()) + " scalars and " +
                             std::to_string(vectors.size()) + " vector values, expected " +
                             std::to_string(s.columns.scalars.size()) + " and " +
                             std::to_string(3 * s.columns.vectors.size()));
  }
  for (std::size_t i = 0; i < scalars.size(); ++i) s.scalar_buffer[i].push_back(scalars[i]);
  for (std::size_t i = 0; i < s.columns.vectors.size(); ++i) {
    s.vector_buffer[i].insert(s.vector_buffer[i].end(), vectors.begin() + 3 * i,
                              vectors.begin() + 3 * i + 3);
  }
  ++s.pending;
  if (s.pending >= s.flush_every) s.write_pending();
}

void HistoryWriter::flush() {
  Impl& s = *impl_;
  if (!s.root || !s.file.valid()) return;
  s.write_pending();
  check(H5Fflush(s.file.get(), H5F_SCOPE_LOCAL), s.path, "/", "flush");
}

long HistoryWriter::truncate_after(double time) {
  Impl& s = *impl_;
  if (!s.root) return 0;
  if (s.time_column < 0) {
    throw std::runtime_error("icepd: history file '" + s.path +
                             "': truncate_after needs a scalar column named 'time'");
  }
  s.write_pending();
  const hid_t dset = s.scalar_sets[static_cast<std::size_t>(s.time_column)].get();
  std::vector<double> times(static_cast<std::size_t>(s.written));
  if (!times.empty()) {
    check(H5Dread(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, times.data()), s.path,
          "time", "read dataset");
  }
  // Keep the leading rows with time <= t (NaN counts as later than any t).
  long keep = 0;
  while (keep < s.written && times[static_cast<std::size_t>(keep)] <= time) ++keep;
  if (keep != s.written) {
    s.set_rows(keep);
    s.written = keep;
  }
  check(H5Fflush(s.file.get(), H5F_SCOPE_LOCAL), s.path, "/", "flush");
  return keep;
}

long HistoryWriter::rows() const {
  return impl_->root ? impl_->written + impl_->pending : 0;
}

// =============================================================================================
// FieldWriter

struct FieldWriter::Impl {
  MPI_Comm comm = MPI_COMM_NULL;
  int rank = 0;
  std::string h5_path;
  std::string xdmf_path;
  std::string h5_reference; // h5 file name as written in the XDMF (relative to its directory)
  long global_rows = 0;
  long first_row = 0;
  long rows = 0;
  struct Snapshot {
    long step = 0;
    double time = 0.0;
    std::vector<std::pair<std::string, int>> fields; // name, components
  };
  std::vector<Snapshot> snapshots; // sorted by step
  Hid dxpl;                        // collective transfer
  Hid file;

  // Select this rank's rows of a (global_rows, width) dataspace, and a matching memory space.
  std::pair<Hid, Hid> selection(hid_t dset, int width, const std::string& object) const;
  void write_rows(hid_t dset, hid_t mem_type, int width, const void* data,
                  const std::string& object) const;
  Hid create_dataset(hid_t loc, const std::string& name, hid_t file_type, int width,
                     const std::string& object) const;
  void scan_snapshots();
  std::string xdmf_text() const;
  void write_xdmf() const;
};

std::pair<Hid, Hid> FieldWriter::Impl::selection(hid_t dset, int width,
                                                 const std::string& object) const {
  Hid fspace(check_id(H5Dget_space(dset), h5_path, object, "get the dataspace of"), H5Sclose);
  const int rank_n = width == 1 ? 1 : 2;
  const hsize_t one[2] = {1, static_cast<hsize_t>(width)};
  if (rows == 0) {
    check(H5Sselect_none(fspace.get()), h5_path, object, "select rows of");
    Hid mspace = simple_space(rank_n, one);
    check(H5Sselect_none(mspace.get()), h5_path, object, "select memory for");
    return {std::move(fspace), std::move(mspace)};
  }
  const hsize_t start[2] = {static_cast<hsize_t>(first_row), 0};
  const hsize_t count[2] = {static_cast<hsize_t>(rows), static_cast<hsize_t>(width)};
  check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, count, nullptr), h5_path,
        object, "select rows of");
  return {std::move(fspace), simple_space(rank_n, count)};
}

void FieldWriter::Impl::write_rows(hid_t dset, hid_t mem_type, int width, const void* data,
                                   const std::string& object) const {
  auto [fspace, mspace] = selection(dset, width, object);
  static const double dummy[3] = {0.0, 0.0, 0.0};
  const void* buf = rows == 0 || data == nullptr ? static_cast<const void*>(dummy) : data;
  check(H5Dwrite(dset, mem_type, mspace.get(), fspace.get(), dxpl.get(), buf), h5_path, object,
        "write");
}

Hid FieldWriter::Impl::create_dataset(hid_t loc, const std::string& name, hid_t file_type,
                                      int width, const std::string& object) const {
  const hsize_t dims[2] = {static_cast<hsize_t>(global_rows), static_cast<hsize_t>(width)};
  Hid space = simple_space(width == 1 ? 1 : 2, dims);
  Hid lcpl = make_plist(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  return Hid(check_id(H5Dcreate2(loc, name.c_str(), file_type, space.get(), lcpl.get(), H5P_DEFAULT,
                                 H5P_DEFAULT),
                      h5_path, object, "create dataset"),
             H5Dclose);
}

// Rebuild the snapshot list from the file (mode "append"). Every rank reads the same metadata.
void FieldWriter::Impl::scan_snapshots() {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    const std::string n = name;
    if (n.rfind("step_", 0) == 0) static_cast<std::vector<std::string>*>(data)->push_back(n);
    return 0;
  };
  check(H5Literate(file.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names), h5_path, "/",
        "list the groups of");
  snapshots.clear();
  for (const auto& gname : names) {
    const std::string object = "/" + gname;
    Hid group(
        check_id(H5Gopen2(file.get(), gname.c_str(), H5P_DEFAULT), h5_path, object, "open group"),
        H5Gclose);
    Snapshot snap;
    snap.step = static_cast<long>(read_numeric_attribute<std::int64_t>(
        group.get(), "step", H5T_NATIVE_INT64, h5_path, object));
    snap.time =
        read_numeric_attribute<double>(group.get(), "time", H5T_NATIVE_DOUBLE, h5_path, object);
    std::vector<std::string> fields;
    auto collect_all = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
      static_cast<std::vector<std::string>*>(data)->push_back(name);
      return 0;
    };
    if (H5Literate(group.get(), H5_INDEX_CRT_ORDER, H5_ITER_INC, nullptr, collect_all, &fields) <
        0) {
      fields.clear(); // group written without creation order: fall back to name order
      check(H5Literate(group.get(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect_all, &fields),
            h5_path, object, "list the datasets of");
    }
    for (const auto& f : fields) {
      const std::string fobject = object + "/" + f;
      Hid dset(H5Dopen2(group.get(), f.c_str(), H5P_DEFAULT), H5Dclose);
      if (!dset.valid()) continue; // not a dataset
      const auto dims = dataset_dims(dset.get(), h5_path, fobject);
      if (dims.empty() || static_cast<long>(dims[0]) != global_rows) continue;
      const int comps = dims.size() == 1 ? 1 : static_cast<int>(dims[1]);
      snap.fields.emplace_back(f, comps);
    }
    snapshots.push_back(std::move(snap));
  }
  std::sort(snapshots.begin(), snapshots.end(),
            [](const Snapshot& a, const Snapshot& b) { return a.step < b.step; });
}

std::string FieldWriter::Impl::xdmf_text() const {
  const std::string n = std::to_string(global_rows);
  const std::string h5 = xml_escape(h5_reference);
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n"
    << "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
    << "<Xdmf Version=\"3.0\">\n"
    << "  <Domain>\n"
    << "    <Grid Name=\"fields\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  for (const auto& snap : snapshots) {
    const std::string g = step_group_name(snap.step);
    x << "      <Grid Name=\"" << g << "\" GridType=\"Uniform\">\n"
      << "        <Time Value=\"" << format_double(snap.time) << "\"/>\n"
      << "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
      << "\" NodesPerElement=\"1\">\n"
      << "          <DataItem Dimensions=\"" << n
      << "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" << h5
      << ":/connectivity</DataItem>\n"
      << "        </Topology>\n"
      << "        <Geometry GeometryType=\"XYZ\">\n"
      << "          <DataItem Dimensions=\"" << n
      << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5
      << ":/position</DataItem>\n"
      << "        </Geometry>\n"
      << "        <Attribute Name=\"body\" AttributeType=\"Scalar\" Center=\"Node\">\n"
      << "          <DataItem Dimensions=\"" << n
      << "\" NumberType=\"Int\" Precision=\"4\" Format=\"HDF\">" << h5 << ":/body</DataItem>\n"
      << "        </Attribute>\n";
    for (const auto& [name, comps] : snap.fields) {
      const std::string ename = xml_escape(name);
      x << "        <Attribute Name=\"" << ename << "\" AttributeType=\""
        << (comps == 1 ? "Scalar" : "Vector") << "\" Center=\"Node\">\n"
        << "          <DataItem Dimensions=\"" << n << (comps == 1 ? "" : " 3")
        << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << h5 << ":/" << g << "/"
        << ename << "</DataItem>\n"
        << "        </Attribute>\n";
    }
    x << "      </Grid>\n";
  }
  x << "    </Grid>\n"
    << "  </Domain>\n"
    << "</Xdmf>\n";
  return x.str();
}

void FieldWriter::Impl::write_xdmf() const {
  write_text_file_atomic(xdmf_path, xdmf_text());
}

FieldWriter::FieldWriter(MPI_Comm comm, const std::string& h5_path, const std::string& xdmf_path,
                         long global_rows, long first_row, long rows,
                         const double* reference_positions, const int* body_index,
                         const std::vector<std::string>& body_names, const std::string& mode)
    : impl_(std::make_unique<Impl>()) {
  Impl& s = *impl_;
  s.comm = comm;
  MPI_Comm_rank(comm, &s.rank);
  s.h5_path = h5_path;
  s.xdmf_path = xdmf_path;
  s.global_rows = global_rows;
  s.first_row = first_row;
  s.rows = rows;
  quiet_hdf5();

  // Arguments: every rank checks the same gathered blocks, so all throw or none do.
  {
    std::string error;
    int size = 1;
    MPI_Comm_size(comm, &size);
    const long mine[2] = {first_row, rows};
    std::vector<long> blocks(2 * static_cast<std::size_t>(size));
    MPI_Allgather(mine, 2, MPI_LONG, blocks.data(), 2, MPI_LONG, comm);
    long next = 0;
    for (int r = 0; r < size && error.empty(); ++r) {
      const long f = blocks[2 * static_cast<std::size_t>(r)];
      const long n = blocks[2 * static_cast<std::size_t>(r) + 1];
      if (n < 0 || (n > 0 && f != next)) {
        error = "icepd: field file '" + h5_path + "': rank " + std::to_string(r) +
                " passed rows [" + std::to_string(f) + ", " + std::to_string(f + n) +
                "), expected a block starting at " + std::to_string(next) +
                " (blocks must tile the rows in rank order)";
      }
      if (n > 0) next = f + n;
    }
    if (error.empty() && next != global_rows) {
      error = "icepd: field file '" + h5_path + "': the ranks' blocks cover " +
              std::to_string(next) + " rows, expected global_rows = " + std::to_string(global_rows);
    }
    if (error.empty() && mode == "create" && rows > 0 &&
        (reference_positions == nullptr || body_index == nullptr)) {
      error = "icepd: field file '" + h5_path + "': rank " + std::to_string(s.rank) +
              " has rows but no reference positions or body indices";
    }
    if (mode != "create" && mode != "append") {
      error = "icepd: field file '" + h5_path + "': unknown mode '" + mode +
              "' (expected \"create\" or \"append\")";
    }
    throw_if_any(comm, error);
  }
  {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path h5 = fs::absolute(h5_path, ec).lexically_normal();
    const fs::path dir = fs::absolute(xdmf_path, ec).lexically_normal().parent_path();
    s.h5_reference = h5.lexically_proximate(dir).generic_string();
  }

  // Existence is decided once, on rank 0, so every rank takes the same branch.
  int exists = s.rank == 0 ? static_cast<int>(file_exists(h5_path)) : 0;
  MPI_Bcast(&exists, 1, MPI_INT, 0, comm);
  if (mode == "create" && exists) {
    throw std::runtime_error("icepd: field file '" + h5_path +
                             "' already exists; mode \"create\" never overwrites (use a new "
                             "output directory, or restart to append)");
  }
  if (mode == "append" && !exists) {
    throw std::runtime_error("icepd: field file '" + h5_path +
                             "' does not exist (mode \"append\" reopens an existing file)");
  }

  std::string error;
  try {
    Hid fapl = make_plist(H5P_FILE_ACCESS);
    check(H5Pset_fapl_mpio(fapl.get(), comm, MPI_INFO_NULL), h5_path, "/",
          "set the MPI-IO driver for");
    H5Pset_file_locking(fapl.get(), 1, 1);
    H5Pset_all_coll_metadata_ops(fapl.get(), 1);
    H5Pset_coll_metadata_write(fapl.get(), 1);
    s.dxpl = make_plist(H5P_DATASET_XFER);
    check(H5Pset_dxpl_mpio(s.dxpl.get(), H5FD_MPIO_COLLECTIVE), h5_path, "/",
          "set collective transfers for");
    if (mode == "create") {
      s.file = Hid(check_id(H5Fcreate(h5_path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl.get()),
                            h5_path, "/", "create file"),
                   H5Fclose);
      Hid pos = s.create_dataset(s.file.get(), "position", H5T_IEEE_F64LE, 3, "/position");
      s.write_rows(pos.get(), H5T_NATIVE_DOUBLE, 3, reference_positions, "/position");
      Hid body = s.create_dataset(s.file.get(), "body", H5T_STD_I32LE, 1, "/body");
      s.write_rows(body.get(), H5T_NATIVE_INT, 1, body_index, "/body");
      write_string_array_attribute(body.get(), "bodies", body_names, h5_path, "/body");
      // ParaView's Xdmf3 reader builds Polyvertex cells only from an explicit connectivity.
      std::vector<int> point_index(static_cast<std::size_t>(rows));
      for (long k = 0; k < rows; ++k) point_index[k] = static_cast<int>(first_row + k);
      Hid conn = s.create_dataset(s.file.get(), "connectivity", H5T_STD_I32LE, 1, "/connectivity");
      s.write_rows(conn.get(), H5T_NATIVE_INT, 1, point_index.data(), "/connectivity");
      std::string joined;
      for (std::size_t i = 0; i < body_names.size(); ++i) {
        joined += (i > 0 ? "," : "") + body_names[i];
      }
      write_string_attribute(s.file.get(), "bodies", joined, h5_path, "/");
      check(H5Fflush(s.file.get(), H5F_SCOPE_GLOBAL), h5_path, "/", "flush");
    } else {
      s.file = Hid(
          check_id(H5Fopen(h5_path.c_str(), H5F_ACC_RDWR, fapl.get()), h5_path, "/", "open file"),
          H5Fclose);
      Hid pos(check_id(H5Dopen2(s.file.get(), "position", H5P_DEFAULT), h5_path, "/position",
                       "open dataset"),
              H5Dclose);
      const auto dims = dataset_dims(pos.get(), h5_path, "/position");
      if (dims.size() != 2 || static_cast<long>(dims[0]) != global_rows || dims[1] != 3) {
        throw std::runtime_error(
            "icepd: field file '" + h5_path + "': /position has " +
            (dims.empty() ? std::string("no rows") : std::to_string(dims[0]) + " rows") +
            ", expected (" + std::to_string(global_rows) + ", 3) for mode \"append\"");
      }
      s.scan_snapshots();
    }
  } catch (const std::exception& e) {
    error = e.what();
  }
  // HDF5 failures here are collective (same metadata on every rank); the reduction makes sure.
  try {
    throw_if_any(comm, error);
  } catch (...) {
    s.file.reset();
    throw;
  }
}

FieldWriter::~FieldWriter() {
  if (!impl_) return;
  // Collective close; errors cannot be reported from here.
  impl_->file.reset();
  impl_->dxpl.reset();
}

void FieldWriter::write_snapshot(long step, double time, const std::vector<FieldBlock>& fields) {
  Impl& s = *impl_;
  const std::string gname = step_group_name(step);
  const std::string object = "/" + gname;
  {
    std::string error;
    for (std::size_t i = 0; i < fields.size() && error.empty(); ++i) {
      const auto& f = fields[i];
      if (f.name.empty() || f.name.find('/') != std::string::npos)
        error = "field name '" + f.name + "' must be non-empty and contain no '/'";
      else if (f.components != 1 && f.components != 3)
        error = "field '" + f.name + "' has " + std::to_string(f.components) +
                " components (1 or 3 allowed)";
      else if (s.rows > 0 && f.data == nullptr)
        error = "field '" + f.name + "' has no data";
      for (std::size_t j = 0; j < i && error.empty(); ++j)
        if (fields[j].name == f.name) error = "field '" + f.name + "' is given twice";
    }
    // Every rank must describe the same snapshot, or the collective calls would not match.
    std::string signature = gname + "|" + format_double(time);
    for (const auto& f : fields) signature += "|" + f.name + ":" + std::to_string(f.components);
    std::uint64_t hash = 1469598103934665603ULL; // FNV-1a
    for (unsigned char c : signature) hash = (hash ^ c) * 1099511628211ULL;
    std::uint64_t lo = hash;
    std::uint64_t hi = hash;
    MPI_Allreduce(MPI_IN_PLACE, &lo, 1, MPI_UINT64_T, MPI_MIN, s.comm);
    MPI_Allreduce(MPI_IN_PLACE, &hi, 1, MPI_UINT64_T, MPI_MAX, s.comm);
    if (error.empty() && lo != hi) error = "ranks passed different steps, times or field lists";
    if (!error.empty()) error = "icepd: field file '" + s.h5_path + "', " + object + ": " + error;
    throw_if_any(s.comm, error);
  }

  std::string error;
  try {
    // Rewriting a step (restart) replaces it.
    const htri_t exists = H5Lexists(s.file.get(), gname.c_str(), H5P_DEFAULT);
    check(exists, s.h5_path, object, "look up");
    if (exists > 0) {
      check(H5Ldelete(s.file.get(), gname.c_str(), H5P_DEFAULT), s.h5_path, object, "delete");
    }
    // Track creation order so a reopened file lists the fields in the order they were given.
    Hid gcpl = make_plist(H5P_GROUP_CREATE);
    H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
    Hid group(
        check_id(H5Gcreate2(s.file.get(), gname.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT),
                 s.h5_path, object, "create group"),
        H5Gclose);
    write_numeric_attribute<std::int64_t>(group.get(), "step", H5T_STD_I64LE, H5T_NATIVE_INT64,
                                          static_cast<std::int64_t>(step), s.h5_path, object);
    write_numeric_attribute<double>(group.get(), "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, time,
                                    s.h5_path, object);
    Impl::Snapshot snap;
    snap.step = step;
    snap.time = time;
    for (const auto& f : fields) {
      const std::string fobject = object + "/" + f.name;
      Hid dset = s.create_dataset(group.get(), f.name, H5T_IEEE_F64LE, f.components, fobject);
      s.write_rows(dset.get(), H5T_NATIVE_DOUBLE, f.components, f.data, fobject);
      snap.fields.emplace_back(f.name, f.components);
    }
    group.reset();
    check(H5Fflush(s.file.get(), H5F_SCOPE_GLOBAL), s.h5_path, "/", "flush");
    auto it = std::find_if(s.snapshots.begin(), s.snapshots.end(),
                           [&](const Impl::Snapshot& x) { return x.step == step; });
    if (it != s.snapshots.end()) s.snapshots.erase(it);
    s.snapshots.insert(std::upper_bound(s.snapshots.begin(), s.snapshots.end(), step,
                                        [](long v, const Impl::Snapshot& x) { return v < x.step; }),
                       std::move(snap));
    if (s.rank == 0) s.write_xdmf();
  } catch (const std::exception& e) {
    error = e.what();
  }
  throw_if_any(s.comm, error);
}

std::vector<double> FieldWriter::read_block(long step, const std::string& name, int components) {
  Impl& s = *impl_;
  const std::string gname = step_group_name(step);
  const std::string object = "/" + gname + "/" + name;
  std::string error;
  std::vector<double> out;
  try {
    if (components != 1 && components != 3) {
      throw std::runtime_error("icepd: field file '" + s.h5_path + "': read_block of '" + object +
                               "' with " + std::to_string(components) + " components");
    }
    if (!path_exists(s.file.get(), gname + "/" + name)) {
      throw std::runtime_error("icepd: field file '" + s.h5_path + "' has no dataset '" + object +
                               "'");
    }
    Hid dset(check_id(H5Dopen2(s.file.get(), (gname + "/" + name).c_str(), H5P_DEFAULT), s.h5_path,
                      object, "open dataset"),
             H5Dclose);
    const auto dims = dataset_dims(dset.get(), s.h5_path, object);
    const bool ok =
        !dims.empty() && static_cast<long>(dims[0]) == s.global_rows &&
        (components == 1 ? dims.size() == 1 : dims.size() == 2 && static_cast<int>(dims[1]) == 3);
    if (!ok) {
      throw std::runtime_error("icepd: field file '" + s.h5_path + "': dataset '" + object +
                               "' does not have shape (" + std::to_string(s.global_rows) +
                               (components == 1 ? ",)" : ", 3)"));
    }
    out.resize(static_cast<std::size_t>(s.rows) * static_cast<std::size_t>(components));
    auto [fspace, mspace] = s.selection(dset.get(), components, object);
    double dummy[3];
    check(H5Dread(dset.get(), H5T_NATIVE_DOUBLE, mspace.get(), fspace.get(), s.dxpl.get(),
                  out.empty() ? dummy : out.data()),
          s.h5_path, object, "read");
  } catch (const std::exception& e) {
    error = e.what();
  }
  throw_if_any(s.comm, error);
  return out;
}

// =============================================================================================
// JSON

namespace {

void json_string(std::string& out, const std::string& s) {
  out += '"';
  for (char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
    case '"':
      out += "\\\"";
      break;
    case '\\':
      out += "\\\\";
      break;
    case '\b':
      out += "\\b";
      break;
    case '\f':
      out += "\\f";
      break;
    case '\n':
      out += "\\n";
      break;
    case '\r':
      out += "\\r";
      break;
    case '\t':
      out += "\\t";
      break;
    default:
      if (c < 0x20 || c == 0x7f) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
        out += buf;
      } else {
        out += ch; // UTF-8 passes through unchanged
      }
    }
  }
  out += '"';
}

void json_emit(std::string& out, const JsonValue& v, int indent, int level) {
  auto newline = [&](int lvl) {
    if (indent <= 0) return;
    out += '\n';
    out.append(static_cast<std::size_t>(indent) * static_cast<std::size_t>(lvl), ' ');
  };
  std::visit(
      [&](const auto& x) {
        using T = std::decay_t<decltype(x)>;
        if constexpr (std::is_same_v<T, std::nullptr_t>) {
          out += "null";
        } else if constexpr (std::is_same_v<T, bool>) {
          out += x ? "true" : "false";
        } else if constexpr (std::is_same_v<T, double>) {
          out += std::isfinite(x) ? format_double(x) : "null";
        } else if constexpr (std::is_same_v<T, long>) {
          out += std::to_string(x);
        } else if constexpr (std::is_same_v<T, std::string>) {
          json_string(out, x);
        } else if constexpr (std::is_same_v<T, JsonObject>) {
          if (x.empty()) {
            out += "{}";
            return;
          }
          out += '{';
          for (std::size_t i = 0; i < x.size(); ++i) {
            if (i > 0) out += ',';
            newline(level + 1);
            json_string(out, x[i].first);
            out += indent > 0 ? ": " : ":";
            json_emit(out, x[i].second, indent, level + 1);
          }
          newline(level);
          out += '}';
        } else if constexpr (std::is_same_v<T, JsonArray>) {
          if (x.empty()) {
            out += "[]";
            return;
          }
          out += '[';
          for (std::size_t i = 0; i < x.size(); ++i) {
            if (i > 0) out += ',';
            newline(level + 1);
            json_emit(out, x[i], indent, level + 1);
          }
          newline(level);
          out += ']';
        }
      },
      v.value);
}

} // namespace

std::string to_json(const JsonValue& value, int indent) {
  std::string out;
  json_emit(out, value, indent, 0);
  return out;
}

void write_text_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  auto fail = [&](const std::string& what, int err) {
    ::unlink(tmp.c_str());
    throw std::runtime_error("icepd: cannot write '" + path + "': " + what + ": " +
                             std::strerror(err));
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    throw std::runtime_error("icepd: cannot write '" + path + "': open '" + tmp +
                             "': " + std::strerror(err));
  }
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      fail("write '" + tmp + "'", err);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const int err = errno;
    ::close(fd);
    fail("fsync '" + tmp + "'", err);
  }
  if (::close(fd) != 0) fail("close '" + tmp + "'", errno);
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail("rename '" + tmp + "'", errno);
  // Make the rename itself durable; failure here does not lose the file, so it is not an error.
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

} // namespace icepd
