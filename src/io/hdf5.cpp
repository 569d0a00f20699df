#include "icepd/io/hdf5.hpp"

#include "icepd/core/collective.hpp"
#include "icepd/core/fault.hpp"

#include <algorithm>
#include <cstddef>
#include <stdexcept>

namespace icepd::h5 {

struct FileState {
  std::string path;
  Handle dxpl;                   // collective transfers; invalid (H5P_DEFAULT) for a serial file
  MPI_Comm comm = MPI_COMM_NULL; // a collective file's communicator (not owned)
  int rank = 0;
  mutable long collective_calls = 0; // collective transfers prepared (the test hook counts)
  hid_t transfer() const { return dxpl.valid() ? dxpl.get() : H5P_DEFAULT; }
};

// =============================================================================================
// Handles and errors

Handle& Handle::operator=(Handle&& other) noexcept {
  if (this != &other) {
    reset();
    id_ = other.id_;
    closer_ = other.closer_;
    other.id_ = -1;
  }
  return *this;
}

void Handle::reset() {
  if (id_ >= 0 && closer_ != nullptr) closer_(id_);
  id_ = -1;
}

hid_t Handle::release() {
  const hid_t id = id_;
  id_ = -1;
  return id;
}

void quiet() {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

bool deflate_available() {
  if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0) return false;
  unsigned config = 0;
  if (H5Zget_filter_info(H5Z_FILTER_DEFLATE, &config) < 0) return false;
  return (config & H5Z_FILTER_CONFIG_ENCODE_ENABLED) != 0 &&
         (config & H5Z_FILTER_CONFIG_DECODE_ENABLED) != 0;
}

std::string error_text() {
  std::string text;
  auto walk = [](unsigned n, const H5E_error2_t* err, void* data) -> herr_t {
    if (n != 0 || err == nullptr) return 0;
    auto& out = *static_cast<std::string*>(data);
    out = err->desc != nullptr ? err->desc : "";
    char minor[256] = {0};
    if (H5Eget_msg(err->min_num, nullptr, minor, sizeof minor) > 0 && minor[0] != '\0')
      out += out.empty() ? std::string(minor) : std::string(" (") + minor + ")";
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &text);
  return text;
}

void fail(const std::string& file, const std::string& object, const std::string& what) {
  std::string msg = "icepd: HDF5 could not " + what + " '" + object + "' in '" + file + "'";
  const std::string detail = error_text();
  if (!detail.empty()) msg += ": " + detail;
  throw std::runtime_error(msg);
}

namespace {

Handle property_list(hid_t cls) {
  return Handle(H5Pcreate(cls), H5Pclose);
}

Handle simple_space(int rank, const hsize_t* dims, const hsize_t* max_dims = nullptr) {
  return Handle(H5Screate_simple(rank, dims, max_dims), H5Sclose);
}

Handle utf8_string_type() {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  return type;
}

// A link creation list that makes the missing groups of a/b/c.
Handle intermediate_groups() {
  Handle lcpl = property_list(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  return lcpl;
}

template <typename T> struct Scalar;
template <> struct Scalar<std::int32_t> {
  static hid_t file() { return H5T_STD_I32LE; }
  static hid_t memory() { return H5T_NATIVE_INT32; }
};
template <> struct Scalar<std::int64_t> {
  static hid_t file() { return H5T_STD_I64LE; }
  static hid_t memory() { return H5T_NATIVE_INT64; }
};
template <> struct Scalar<double> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t memory() { return H5T_NATIVE_DOUBLE; }
};

} // namespace

// =============================================================================================
// Node

Node::Node(Handle handle, std::shared_ptr<const FileState> state, std::string path)
    : handle_(std::move(handle)), state_(std::move(state)), path_(std::move(path)) {}

const std::string& Node::file() const {
  static const std::string none = "(no file)";
  return state_ ? state_->path : none;
}

std::string Node::child_path(const std::string& name) const {
  return path_ == "/" ? "/" + name : path_ + "/" + name;
}

Node Node::make_child(hid_t id, herr_t (*closer)(hid_t), const std::string& name) const {
  return Node(Handle(id, closer), state_, child_path(name));
}

bool Node::exists(const std::string& name) const {
  for (std::size_t slash = name.find('/');; slash = name.find('/', slash + 1)) {
    const std::string prefix = name.substr(0, slash);
    if (!prefix.empty() && H5Lexists(id(), prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    if (slash == std::string::npos) return true;
  }
}

void Node::remove(const std::string& name) const {
  if (H5Ldelete(id(), name.c_str(), H5P_DEFAULT) < 0) h5::fail(file(), child_path(name), "delete");
}

std::vector<std::string> Node::links() const {
  std::vector<std::string> names;
  auto collect = [](hid_t, const char* name, const H5L_info_t*, void* data) -> herr_t {
    static_cast<std::vector<std::string>*>(data)->push_back(name);
    return 0;
  };
  if (H5Literate(id(), H5_INDEX_CRT_ORDER, H5_ITER_INC, nullptr, collect, &names) < 0) {
    names.clear(); // creation order not tracked
    check(H5Literate(id(), H5_INDEX_NAME, H5_ITER_INC, nullptr, collect, &names),
          "list the links of");
  }
  return names;
}

Node Node::open_group(const std::string& name) const {
  const hid_t g = H5Gopen2(id(), name.c_str(), H5P_DEFAULT);
  if (g < 0) h5::fail(file(), child_path(name), "open group");
  return make_child(g, H5Gclose, name);
}

Node Node::create_group(const std::string& name, bool track_creation_order) const {
  Handle gcpl = property_list(H5P_GROUP_CREATE);
  if (track_creation_order)
    H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
  Handle lcpl = intermediate_groups();
  const hid_t g = H5Gcreate2(id(), name.c_str(), lcpl.get(), gcpl.get(), H5P_DEFAULT);
  if (g < 0) h5::fail(file(), child_path(name), "create group");
  return make_child(g, H5Gclose, name);
}

Node Node::open_dataset(const std::string& name) const {
  const hid_t d = H5Dopen2(id(), name.c_str(), H5P_DEFAULT);
  if (d < 0) h5::fail(file(), child_path(name), "open dataset");
  return make_child(d, H5Dclose, name);
}

Node Node::try_open_dataset(const std::string& name) const {
  const hid_t d = H5Dopen2(id(), name.c_str(), H5P_DEFAULT);
  return d < 0 ? Node() : make_child(d, H5Dclose, name);
}

Node Node::create_dataset(const std::string& name, hid_t file_type,
                          const std::vector<hsize_t>& dims, const std::vector<hsize_t>& max_dims,
                          const std::vector<hsize_t>& chunk, int deflate_level) const {
  const int rank = static_cast<int>(dims.size());
  Handle space = simple_space(rank, dims.data(), max_dims.empty() ? nullptr : max_dims.data());
  Handle dcpl = property_list(H5P_DATASET_CREATE);
  if (!chunk.empty() && H5Pset_chunk(dcpl.get(), rank, chunk.data()) < 0)
    h5::fail(file(), child_path(name), "set chunking for");
  if (!chunk.empty() && deflate_level > 0) {
    // Shuffle first: the bytes of doubles grouped by significance deflate far better.
    if (H5Pset_shuffle(dcpl.get()) < 0 ||
        H5Pset_deflate(dcpl.get(), static_cast<unsigned>(deflate_level)) < 0)
      h5::fail(file(), child_path(name), "set compression for");
  }
  Handle lcpl = intermediate_groups();
  const hid_t d =
      H5Dcreate2(id(), name.c_str(), file_type, space.get(), lcpl.get(), dcpl.get(), H5P_DEFAULT);
  if (d < 0) h5::fail(file(), child_path(name), "create dataset");
  return make_child(d, H5Dclose, name);
}

Node Node::create_row_dataset(const std::string& name, hid_t file_type, long rows, int width,
                              long chunk_rows, int deflate_level) const {
  std::vector<hsize_t> shape{static_cast<hsize_t>(rows)};
  if (width != 1) shape.push_back(static_cast<hsize_t>(width));
  if (chunk_rows <= 0 || rows <= 0) return create_dataset(name, file_type, shape);
  std::vector<hsize_t> chunk{static_cast<hsize_t>(std::min(chunk_rows, rows))};
  if (width != 1) chunk.push_back(static_cast<hsize_t>(width));
  return create_dataset(name, file_type, shape, {}, chunk, deflate_available() ? deflate_level : 0);
}

std::vector<hsize_t> Node::dims() const {
  Handle space(H5Dget_space(id()), H5Sclose);
  if (!space.valid()) fail("get the dataspace of");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) fail("get the rank of");
  std::vector<hsize_t> out(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), out.data(), nullptr);
  return out;
}

void Node::set_extent(const std::vector<hsize_t>& new_dims) const {
  check(H5Dset_extent(id(), new_dims.data()), "resize dataset");
}

namespace {

// Select rows [first, first + count) of a (n,) or (n, width) dataset and a matching memory
// space; an empty block selects nothing on both sides (a collective transfer still needs the
// call from every rank).
std::pair<Handle, Handle> row_selection(const Node& dset, long first, long count) {
  Handle fspace(H5Dget_space(dset.id()), H5Sclose);
  if (!fspace.valid()) dset.fail("get the dataspace of");
  const int rank = H5Sget_simple_extent_ndims(fspace.get());
  hsize_t dims[2] = {0, 1};
  if (rank < 1 || rank > 2 || H5Sget_simple_extent_dims(fspace.get(), dims, nullptr) < 0)
    dset.fail("select rows (a dataset of rank 1 or 2) of");
  const hsize_t width = rank == 2 ? dims[1] : 1;
  const hsize_t start[2] = {static_cast<hsize_t>(first), 0};
  const hsize_t cnt[2] = {static_cast<hsize_t>(std::max(count, 1L)), width};
  Handle mspace = simple_space(rank, cnt);
  if (count > 0) {
    dset.check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, cnt, nullptr),
               "select rows of");
  } else {
    dset.check(H5Sselect_none(fspace.get()), "select rows of");
    dset.check(H5Sselect_none(mspace.get()), "select memory for");
  }
  return {std::move(fspace), std::move(mspace)};
}

// On a collective file, every rank agrees that its local preparation of a collective call
// (the selection, a property list) succeeded before any rank enters the call: a rank that
// failed alone would otherwise leave the others waiting inside HDF5's MPI-IO, where only the
// failure watchdog can end them (with MPI_Abort). The cost is one MPI_Iallreduce of an int
// per collective transfer. Serial files rethrow the local failure. Throws CollectiveError
// (the same on every rank) naming the failing rank.
void agree_before_collective(const FileState& state, const std::string& local_error) {
  if (state.comm == MPI_COMM_NULL) {
    if (!local_error.empty()) throw std::runtime_error(local_error);
    return;
  }
  throw_if_failed(state.comm, local_error);
}

// row_selection, agreed before the collective transfer it prepares. Test hook
// (docs/reliability.md): ICEPD_TEST_FAULT=h5-prepare:RANK:N fails rank RANK's N-th collective
// transfer of an open file (counted per file) before the call.
std::pair<Handle, Handle> agreed_row_selection(const Node& dset, const FileState& state, long first,
                                               long count) {
  std::pair<Handle, Handle> selection;
  std::string error;
  try {
    selection = row_selection(dset, first, count);
    if (state.comm != MPI_COMM_NULL &&
        fault_due("h5-prepare", state.rank, ++state.collective_calls))
      throw std::runtime_error("icepd: HDF5 could not select rows of '" + dset.path() + "' in '" +
                               state.path + "' (injected: ICEPD_TEST_FAULT=h5-prepare)");
  } catch (const std::exception& e) {
    error = e.what();
  }
  agree_before_collective(state, error);
  return selection;
}

} // namespace

void Node::write_rows(hid_t mem_type, long first, long count, const void* data) const {
  auto [fspace, mspace] = agreed_row_selection(*this, *state_, first, count);
  static const double dummy[3] = {0.0, 0.0, 0.0};
  const void* buf = count > 0 && data != nullptr ? data : static_cast<const void*>(dummy);
  check(H5Dwrite(id(), mem_type, mspace.get(), fspace.get(), state_->transfer(), buf), "write");
}

void Node::read_rows(hid_t mem_type, long first, long count, void* data) const {
  auto [fspace, mspace] = agreed_row_selection(*this, *state_, first, count);
  double dummy[3] = {0.0, 0.0, 0.0};
  void* buf = count > 0 && data != nullptr ? data : static_cast<void*>(dummy);
  check(H5Dread(id(), mem_type, mspace.get(), fspace.get(), state_->transfer(), buf), "read");
}

// =============================================================================================
// Attributes

bool Node::has_attribute(const std::string& name) const {
  const htri_t exists = H5Aexists(id(), name.c_str());
  if (exists < 0) h5::fail(file(), path_ + "@" + name, "query attribute");
  return exists > 0;
}

template <AttributeType T>
void Node::write_attribute(const std::string& name, const std::type_identity_t<T>& value) const {
  const std::string where = path_ + "@" + name;
  if (has_attribute(name) && H5Adelete(id(), name.c_str()) < 0)
    h5::fail(file(), where, "delete attribute");
  Handle type;
  Handle space;
  hid_t file_type = -1, mem_type = -1;
  const void* buf = nullptr;
  std::vector<const char*> texts;
  if constexpr (std::is_same_v<T, std::string> || std::is_same_v<T, std::vector<std::string>>) {
    type = utf8_string_type();
    file_type = mem_type = type.get();
    if constexpr (std::is_same_v<T, std::string>) {
      texts.push_back(value.c_str());
      space = Handle(H5Screate(H5S_SCALAR), H5Sclose);
    } else {
      for (const auto& v : value) texts.push_back(v.c_str());
      const hsize_t n = texts.size();
      space = texts.empty() ? Handle(H5Screate(H5S_NULL), H5Sclose) : simple_space(1, &n);
    }
    buf = texts.data();
  } else if constexpr (std::is_same_v<T, std::vector<double>>) {
    file_type = H5T_IEEE_F64LE;
    mem_type = H5T_NATIVE_DOUBLE;
    const hsize_t n = value.size();
    space = value.empty() ? Handle(H5Screate(H5S_NULL), H5Sclose) : simple_space(1, &n);
    buf = value.data();
  } else {
    file_type = Scalar<T>::file();
    mem_type = Scalar<T>::memory();
    space = Handle(H5Screate(H5S_SCALAR), H5Sclose);
    buf = &value;
  }
  Handle attr(H5Acreate2(id(), name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.valid()) h5::fail(file(), where, "create attribute");
  if (H5Sget_simple_extent_type(space.get()) == H5S_NULL) return; // empty array: nothing to write
  if (H5Awrite(attr.get(), mem_type, buf) < 0) h5::fail(file(), where, "write attribute");
}

template <AttributeType T> T Node::read_attribute(const std::string& name) const {
  const std::string where = path_ + "@" + name;
  Handle attr(H5Aopen(id(), name.c_str(), H5P_DEFAULT), H5Aclose);
  if (!attr.valid()) h5::fail(file(), where, "open attribute");
  T value{};
  if constexpr (std::is_same_v<T, std::string> || std::is_same_v<T, std::vector<std::string>>) {
    Handle type = utf8_string_type();
    Handle stored(H5Aget_type(attr.get()), H5Tclose);
    if (stored.valid()) H5Tset_cset(type.get(), H5Tget_cset(stored.get())); // no cset conversion
    Handle space(H5Aget_space(attr.get()), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    std::vector<char*> texts(static_cast<std::size_t>(std::max<hssize_t>(n, 0)), nullptr);
    if (!texts.empty() && H5Aread(attr.get(), type.get(), texts.data()) < 0)
      h5::fail(file(), where, "read attribute");
    for (char* t : texts) {
      std::string text = t != nullptr ? t : "";
      H5free_memory(t);
      if constexpr (std::is_same_v<T, std::string>)
        value = std::move(text);
      else
        value.push_back(std::move(text));
    }
  } else if constexpr (std::is_same_v<T, std::vector<double>>) {
    Handle space(H5Aget_space(attr.get()), H5Sclose);
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    value.resize(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
    if (!value.empty() && H5Aread(attr.get(), H5T_NATIVE_DOUBLE, value.data()) < 0)
      h5::fail(file(), where, "read attribute");
  } else {
    if (H5Aread(attr.get(), Scalar<T>::memory(), &value) < 0)
      h5::fail(file(), where, "read attribute");
  }
  return value;
}

#define ICEPD_H5_ATTRIBUTE(T)                                                                      \
  template void Node::write_attribute<T>(const std::string&, const std::type_identity_t<T>&)       \
      const;                                                                                       \
  template T Node::read_attribute<T>(const std::string&) const;
ICEPD_H5_ATTRIBUTE(std::int32_t)
ICEPD_H5_ATTRIBUTE(std::int64_t)
ICEPD_H5_ATTRIBUTE(double)
ICEPD_H5_ATTRIBUTE(std::string)
ICEPD_H5_ATTRIBUTE(std::vector<std::string>)
ICEPD_H5_ATTRIBUTE(std::vector<double>)
#undef ICEPD_H5_ATTRIBUTE

// =============================================================================================
// Files

File File::open_with(const std::string& path, Access access, hid_t fapl, Handle dxpl,
                     const std::string& not_openable, MPI_Comm comm) {
  quiet();
  hid_t id = -1;
  const bool create = access == Access::create_exclusive || access == Access::create_truncate;
  switch (access) {
  case Access::create_exclusive:
    id = H5Fcreate(path.c_str(), H5F_ACC_EXCL, H5P_DEFAULT, fapl);
    break;
  case Access::create_truncate:
    id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
    break;
  case Access::read_only:
    id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
    break;
  case Access::read_write:
    id = H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl);
    break;
  }
  if (id < 0) {
    std::string msg = std::string("icepd: HDF5 could not ") + (create ? "create" : "open") +
                      " file '" + path + "'";
    if (!create && !not_openable.empty()) msg += " (" + not_openable + ")";
    const std::string detail = error_text();
    if (!detail.empty()) msg += ": " + detail;
    throw std::runtime_error(msg);
  }
  auto state = std::make_shared<FileState>();
  state->path = path;
  state->dxpl = std::move(dxpl);
  state->comm = comm;
  if (comm != MPI_COMM_NULL) MPI_Comm_rank(comm, &state->rank);
  return File(Handle(id, H5Fclose), std::move(state));
}

File File::open(const std::string& path, Access access, Locking locking) {
  quiet();
  Handle fapl = property_list(H5P_FILE_ACCESS);
  // ignore_when_disabled = 1: file systems that cannot lock are not an error.
  H5Pset_file_locking(fapl.get(), locking == Locking::on ? 1 : 0, 1);
  return open_with(path, access, fapl.get(), Handle(), "");
}

File File::open_collective(MPI_Comm comm, const std::string& path, Access access, Locking locking,
                           const std::string& not_openable) {
  quiet();
  Handle fapl = property_list(H5P_FILE_ACCESS);
  h5::check(H5Pset_fapl_mpio(fapl.get(), comm, MPI_INFO_NULL), path, "/",
            "set the MPI-IO driver for");
  H5Pset_file_locking(fapl.get(), locking == Locking::on ? 1 : 0, 1);
  H5Pset_all_coll_metadata_ops(fapl.get(), 1);
  H5Pset_coll_metadata_write(fapl.get(), 1);
  Handle dxpl = property_list(H5P_DATASET_XFER);
  h5::check(H5Pset_dxpl_mpio(dxpl.get(), H5FD_MPIO_COLLECTIVE), path, "/",
            "set collective transfers for");
  return open_with(path, access, fapl.get(), std::move(dxpl), not_openable, comm);
}

void File::flush() const {
  check(H5Fflush(id(), H5F_SCOPE_GLOBAL), "flush");
}

void File::close() {
  if (!valid()) return;
  if (H5Fclose(handle_.release()) < 0) fail("close");
}

} // namespace icepd::h5
