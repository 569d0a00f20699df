// The one collective error agreement: a failure on some ranks becomes the same exception on
// every rank, so no rank is left waiting in the next collective call while the others unwind.
#pragma once

#include <mpi.h>

#include <stdexcept>
#include <string>

namespace icepd {

// Collective over comm: "" on every rank if every local_error is empty, else the message of
// the lowest rank whose local_error is not empty (the same text on every rank).
std::string agree_on_error(MPI_Comm comm, const std::string& local_error);

// Collective: every rank throws E(message of the lowest failing rank), or none throws.
// E is std::runtime_error unless the caller needs another type (the checkpoint reader throws
// InputError, which lives in the scene layer, for a missing or foreign checkpoint).
template <typename E = std::runtime_error>
void throw_if_any(MPI_Comm comm, const std::string& local_error) {
  std::string message = agree_on_error(comm, local_error);
  if (!message.empty()) throw E(message);
}

// Collective: rank root's text on every rank.
std::string broadcast_string(MPI_Comm comm, const std::string& text, int root = 0);

} // namespace icepd
