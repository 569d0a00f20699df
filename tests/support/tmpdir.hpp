// A temporary directory shared by every rank of a communicator: rank 0 makes it with mkdtemp
// (under $ICEPD_TEST_TMPDIR, else $TMPDIR, else /tmp; on several nodes point it at a shared file
// system) and broadcasts the name. The destructor is collective: after a barrier rank 0 removes
// the directory, unless ICEPD_KEEP_TMP is set (then it prints where it is).
#pragma once

#include <mpi.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace icepd::test {

class SharedTempDir {
public:
  explicit SharedTempDir(MPI_Comm comm = MPI_COMM_WORLD, const std::string& prefix = "icepd-test")
      : comm_(comm) {
    int rank = 0;
    MPI_Comm_rank(comm_, &rank);
    std::string made;
    if (rank == 0) {
      const char* base = std::getenv("ICEPD_TEST_TMPDIR");
      if (base == nullptr || *base == '\0') base = std::getenv("TMPDIR");
      if (base == nullptr || *base == '\0') base = "/tmp";
      std::string pattern = std::string(base) + "/" + prefix + "-XXXXXX";
      std::vector<char> buf(pattern.begin(), pattern.end());
      buf.push_back('\0');
      if (::mkdtemp(buf.data()) != nullptr) made = buf.data();
    }
    int len = static_cast<int>(made.size());
    MPI_Bcast(&len, 1, MPI_INT, 0, comm_);
    made.resize(static_cast<std::size_t>(len));
    if (len > 0) MPI_Bcast(made.data(), len, MPI_CHAR, 0, comm_);
    if (made.empty()) throw std::runtime_error("SharedTempDir: mkdtemp failed");
    path_ = made;
  }
  ~SharedTempDir() {
    MPI_Barrier(comm_);
    int rank = 0;
    MPI_Comm_rank(comm_, &rank);
    if (rank != 0) return;
    if (std::getenv("ICEPD_KEEP_TMP") != nullptr) {
      std::fprintf(stderr, "SharedTempDir: keeping %s\n", path_.c_str());
      return;
    }
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  SharedTempDir(const SharedTempDir&) = delete;
  SharedTempDir& operator=(const SharedTempDir&) = delete;

  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

private:
  MPI_Comm comm_;
  std::string path_;
};

} // namespace icepd::test
