// Output: history.h5 (rank 0, extendable, flushed as it goes), fields.h5 (parallel HDF5,
// collective hyperslab writes in scene-id order) with fields.xdmf, and run.json.
#pragma once

#include <mpi.h>

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace icepd {

// Time series written by rank 0. Columns are declared once; every append() adds one row.
// Scalar columns are datasets of shape (n,), vector columns (n,3). Names may contain '/'
// (e.g. "force/pile"): groups are created as needed. Datasets are chunked and unlimited and the
// file is flushed every flush_every appends, so a killed run keeps what it had sampled.
class HistoryWriter {
public:
  struct Columns {
    std::vector<std::string> scalars; // e.g. "time", "kinetic_energy"
    std::vector<std::string> vectors; // e.g. "force/pile"
  };
  // Collective over comm (only rank 0 touches the file). mode "create" fails if the file
  // exists; "append" opens an existing file with the same columns (restart).
  HistoryWriter(MPI_Comm comm, const std::string& path, const Columns& columns,
                const std::map<std::string, std::string>& string_attributes,
                const std::string& mode = "create", int flush_every = 16);
  ~HistoryWriter();
  HistoryWriter(const HistoryWriter&) = delete;
  HistoryWriter& operator=(const HistoryWriter&) = delete;

  // Rank 0's values are written; other ranks may pass anything (ignored). Not collective.
  // scalars.size() == columns.scalars.size(), vectors.size() == 3 * columns.vectors.size().
  void append(const std::vector<double>& scalars, const std::vector<double>& vectors);
  void flush();
  // Drop rows with time > t (restart seam). Rank 0 only; returns rows kept.
  // (Keeps the leading rows with time <= t; needs a scalar column "time". Flushes first.)
  long truncate_after(double time);
  // Rows written or buffered so far. Meaningful on rank 0; other ranks return 0 (they also
  // return 0 from truncate_after and ignore append/flush).
  long rows() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One per-point array of the local block, rows [first_row, first_row + rows) in scene-id order.
struct FieldBlock {
  std::string name;             // "displacement", "damage", ...
  int components = 1;           // 1 or 3
  const double* data = nullptr; // rows * components values, row-major
};

// Snapshots of per-point fields. Each rank passes a contiguous block of rows in scene-id order
// (the solver scatters to that order); writes are collective hyperslabs. Layout:
//   /position (N,3) reference positions, /body (N,) int32 body index, attribute "bodies"
//   /step_00001234/{displacement,velocity,damage,...} with attributes step, time
// The XDMF file (written by rank 0 after each snapshot, atomically) describes a temporal
// collection of Polyvertex grids that ParaView opens directly.
class FieldWriter {
public:
  // Collective. first_row/rows: this rank's block. Writes position and body once.
  // (mode "append" checks /position has global_rows rows and rebuilds the XDMF step list from
  // the file. /body carries "bodies" as an array of strings; the root group carries "bodies"
  // as one comma-joined string.) The destructor is collective too (it closes the file).
  FieldWriter(MPI_Comm comm, const std::string& h5_path, const std::string& xdmf_path,
              long global_rows, long first_row, long rows, const double* reference_positions,
              const int* body_index, const std::vector<std::string>& body_names,
              const std::string& mode = "create");
  ~FieldWriter();
  FieldWriter(const FieldWriter&) = delete;
  FieldWriter& operator=(const FieldWriter&) = delete;

  // Collective: every rank passes the same field names in the same order. Writing a step that
  // is already in the file (restart) replaces it. The file is flushed before it returns.
  void write_snapshot(long step, double time, const std::vector<FieldBlock>& fields);
  // Read one field of a snapshot back (collective), for restart and tests.
  std::vector<double> read_block(long step, const std::string& name, int components);

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Minimal JSON value for run.json (ordered keys, numbers printed with full precision).
struct JsonValue;
using JsonObject = std::vector<std::pair<std::string, JsonValue>>;
using JsonArray = std::vector<JsonValue>;
struct JsonValue {
  std::variant<std::nullptr_t, bool, double, long, std::string, JsonObject, JsonArray> value;
  JsonValue() : value(nullptr) {}
  JsonValue(std::nullptr_t) : value(nullptr) {} // else nullptr would pick const char*
  JsonValue(bool b) : value(b) {}
  JsonValue(double d) : value(d) {}
  JsonValue(long l) : value(l) {}
  JsonValue(int i) : value(static_cast<long>(i)) {}
  JsonValue(const char* s) : value(std::string(s)) {}
  JsonValue(std::string s) : value(std::move(s)) {}
  JsonValue(JsonObject o) : value(std::move(o)) {}
  JsonValue(JsonArray a) : value(std::move(a)) {}
};
std::string to_json(const JsonValue& value, int indent = 2);
// Write atomically (temporary name, fsync, rename). Caller decides which rank writes.
void write_text_file_atomic(const std::string& path, const std::string& text);

} // namespace icepd
