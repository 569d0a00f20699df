#include "icepd/core/collective.hpp"

#include <cstddef>

namespace icepd {

std::string agree_on_error(MPI_Comm comm, const std::string& local_error) {
  int size = 1;
  MPI_Comm_size(comm, &size);
  if (size == 1) return local_error;
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  const int mine = local_error.empty() ? size : rank;
  int owner = size;
  MPI_Allreduce(&mine, &owner, 1, MPI_INT, MPI_MIN, comm);
  if (owner == size) return "";
  return broadcast_string(comm, local_error, owner);
}

std::string broadcast_string(MPI_Comm comm, const std::string& text, int root) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  int len = rank == root ? static_cast<int>(text.size()) : 0;
  MPI_Bcast(&len, 1, MPI_INT, root, comm);
  std::string out = rank == root ? text : std::string(static_cast<std::size_t>(len), '\0');
  if (len > 0) MPI_Bcast(out.data(), len, MPI_CHAR, root, comm);
  return out;
}

} // namespace icepd
