// The one HDF5 layer (C API) under history.h5, fields.h5 and the checkpoints: owning handles,
// files opened serially or collectively with the property lists each needs, groups, datasets
// written and read by blocks of rows, and attributes. Every failure throws one
// std::runtime_error of the form
//   icepd: HDF5 could not <what> '<object>' in '<file>': <HDF5's own error text>
// and HDF5's automatic error printing is off. A Node must not outlive the File it came from.
#pragma once

#include <hdf5.h>
#include <mpi.h>

#include <cstdint>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace icepd::h5 {

// Owning hid_t with the matching close function; move-only.
class Handle {
public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() { reset(); }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& other) noexcept : id_(other.id_), closer_(other.closer_) { other.id_ = -1; }
  Handle& operator=(Handle&& other) noexcept;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  void reset();
  hid_t release(); // give up ownership without closing

private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

// Switch off HDF5's printing of its error stack (errors are reported as exceptions instead).
void quiet();
// Whether this HDF5 library can both encode and decode the deflate (zlib) filter.
bool deflate_available();
// The innermost entry of HDF5's current error stack ("file signature not found", ...), "" if
// the stack is empty. Call right after the failing call: every HDF5 call resets the stack.
std::string error_text();
[[noreturn]] void fail(const std::string& file, const std::string& object, const std::string& what);
inline hid_t check_id(hid_t id, const std::string& file, const std::string& object,
                      const std::string& what) {
  if (id < 0) fail(file, object, what);
  return id;
}
inline void check(herr_t status, const std::string& file, const std::string& object,
                  const std::string& what) {
  if (status < 0) fail(file, object, what);
}

// Attribute value types: 32- and 64-bit integers (written as little-endian STD_I32LE/I64LE),
// doubles (IEEE_F64LE), variable-length UTF-8 strings, and 1-D arrays of strings (write) or
// doubles (read).
template <typename T>
concept AttributeType = std::is_same_v<T, std::int32_t> || std::is_same_v<T, std::int64_t> ||
    std::is_same_v<T, double> || std::is_same_v<T, std::string> ||
    std::is_same_v<T, std::vector<std::string>> || std::is_same_v<T, std::vector<double>>;

struct FileState; // path and transfer property list shared by a file and its objects

// An open group or dataset (or a file's root group) with the names its errors report.
class Node {
public:
  Node() = default;
  bool valid() const { return handle_.valid(); }
  hid_t id() const { return handle_.get(); }
  const std::string& file() const;
  const std::string& path() const { return path_; } // "/", "/step_00000010/damage", ...
  std::string child_path(const std::string& name) const;
  [[noreturn]] void fail(const std::string& what) const { h5::fail(file(), path_, what); }
  void check(herr_t status, const std::string& what) const {
    if (status < 0) fail(what);
  }

  // Links below a group. Names may contain '/'; created objects get their intermediate groups.
  bool exists(const std::string& name) const; // every component of the path
  void remove(const std::string& name) const;
  // Link names in creation order where the group tracks it, else in name order.
  std::vector<std::string> links() const;
  Node open_group(const std::string& name) const;
  Node create_group(const std::string& name, bool track_creation_order = false) const;
  Node open_dataset(const std::string& name) const;
  // An invalid Node (no error) if name is not a dataset.
  Node try_open_dataset(const std::string& name) const;
  // max_dims (H5S_UNLIMITED allowed) needs chunk; both empty for a fixed-size contiguous set.
  // deflate_level 1-9 (needs chunk) adds the shuffle and deflate filters; 0 stores raw.
  Node create_dataset(const std::string& name, hid_t file_type, const std::vector<hsize_t>& dims,
                      const std::vector<hsize_t>& max_dims = {},
                      const std::vector<hsize_t>& chunk = {}, int deflate_level = 0) const;
  // A fixed-size dataset of `rows` rows: shape (rows,) if width == 1, else (rows, width).
  // chunk_rows > 0: chunks of that many whole rows, compressed with deflate_level (if the
  // HDF5 library has the deflate filter; else chunked only).
  Node create_row_dataset(const std::string& name, hid_t file_type, long rows, int width,
                          long chunk_rows = 0, int deflate_level = 0) const;

  // Datasets of shape (n,) or (n, width), read and written by blocks of whole rows.
  std::vector<hsize_t> dims() const;
  void set_extent(const std::vector<hsize_t>& dims) const;
  // Rows [first, first + count). On a collective file every rank calls (count may be 0) and
  // the transfer is collective; the ranks first agree that each prepared its part (a rank's
  // local failure is thrown on every rank as one CollectiveError, none enters the transfer).
  void write_rows(hid_t mem_type, long first, long count, const void* data) const;
  void read_rows(hid_t mem_type, long first, long count, void* data) const;

  // Attributes of this object. write_attribute replaces an existing one of that name.
  bool has_attribute(const std::string& name) const;
  template <AttributeType T>
  void write_attribute(const std::string& name, const std::type_identity_t<T>& value) const;
  template <AttributeType T> T read_attribute(const std::string& name) const;

protected:
  Node(Handle handle, std::shared_ptr<const FileState> state, std::string path);
  Node make_child(hid_t id, herr_t (*closer)(hid_t), const std::string& name) const;
  Handle handle_;
  std::shared_ptr<const FileState> state_;
  std::string path_;
};

enum class Access { create_exclusive, create_truncate, read_only, read_write };
// on: HDF5's file locking where the file system supports it (a second writer fails);
// off: no locking (the checkpoints, which are written under a temporary name and renamed).
enum class Locking { on, off };

// An open file; as a Node it is the root group "/".
class File : public Node {
public:
  File() = default;
  // One process, serial driver. create_exclusive never truncates an existing file.
  static File open(const std::string& path, Access access, Locking locking = Locking::on);
  // Collective over comm: MPI-IO driver, collective metadata reads and writes, collective
  // dataset transfers. not_openable is added to the error if the file cannot be opened
  // (e.g. "not an HDF5 file, or damaged").
  static File open_collective(MPI_Comm comm, const std::string& path, Access access,
                              Locking locking = Locking::on, const std::string& not_openable = "");
  void flush() const;
  // Close now and report a failure (the destructor closes silently). Collective on a
  // collective file.
  void close();

private:
  File(Handle handle, std::shared_ptr<const FileState> state)
      : Node(std::move(handle), std::move(state), "/") {}
  static File open_with(const std::string& path, Access access, hid_t fapl, Handle dxpl,
                        const std::string& not_openable, MPI_Comm comm = MPI_COMM_NULL);
};

} // namespace icepd::h5
