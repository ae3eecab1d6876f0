// Failure handling across ranks: a step that can fail on some ranks (reading the volume, memory,
// writing a frame) runs on every rank and is followed by one agreement, so a failing rank never
// leaves the others waiting in a later collective call (no hang), and rank 0 reports every
// failing rank's message.
#pragma once
#include <mpi.h>

#include <functional>
#include <string>
#include <vector>

#include "core/error.h"

namespace hpv {

// Thrown on every rank when some rank failed a collective step. On rank 0 what() lists the
// failures ("rank 2: ..."); on the others it is empty (rank 0 speaks for the run).
class CollectiveError : public Error {
 public:
  CollectiveError(const std::string& what, bool input, bool report)
      : Error(what), input_(input), report_(report) {}
  bool input_error() const { return input_; }  // every failure was bad input (exit code 2)
  bool report() const { return report_; }      // this rank prints the message
 private:
  bool input_, report_;
};

// Every rank's string, on rank 0 (an empty vector on the others).
std::vector<std::string> gather_strings(MPI_Comm comm, const std::string& s);

// Runs step() on this rank, then agrees with every rank of comm on whether all succeeded;
// throws CollectiveError on every rank if any failed.
void collective(MPI_Comm comm, const std::string& what, const std::function<void()>& step);

}  // namespace hpv
