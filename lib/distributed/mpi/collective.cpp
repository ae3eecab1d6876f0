#include "collective.h"

#include <new>
#include <vector>

namespace hpv {

namespace {

// 0: success, 1: bad input, 2: any other failure.
int run_step(const std::function<void()>& step, std::string* message) {
  try {
    step();
    return 0;
  } catch (const InputError& e) {
    *message = e.what();
    return 1;
  } catch (const std::bad_alloc&) {
    *message = "out of memory";
    return 2;
  } catch (const std::exception& e) {
    *message = e.what();
    return 2;
  }
}

std::string gather_messages(MPI_Comm comm, int rank, int size, int code, const std::string& message) {
  const std::vector<std::string> messages = gather_strings(comm, code ? message : std::string());
  std::vector<int> codes(rank == 0 ? size : 0);
  MPI_Gather(&code, 1, MPI_INT, codes.data(), 1, MPI_INT, 0, comm);
  std::string out;
  for (std::size_t r = 0; r < codes.size(); ++r) {
    if (!codes[r]) continue;
    if (!out.empty()) out += "; ";
    out += "rank " + std::to_string(r) + ": " + messages[r];
  }
  return out;
}

}  // namespace

std::vector<std::string> gather_strings(MPI_Comm comm, const std::string& s) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  const int len = int(s.size());
  std::vector<int> lens(size), displs(size);
  MPI_Gather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, 0, comm);
  int total = 0;
  for (int r = 0; r < size; ++r) {
    displs[r] = total;
    total += lens[r];
  }
  std::vector<char> all(std::size_t(total) + 1);
  MPI_Gatherv(s.data(), len, MPI_CHAR, all.data(), lens.data(), displs.data(), MPI_CHAR, 0, comm);
  std::vector<std::string> out;
  if (rank == 0)
    for (int r = 0; r < size; ++r) out.emplace_back(all.data() + displs[r], std::size_t(lens[r]));
  return out;
}

void collective(MPI_Comm comm, const std::string& what, const std::function<void()>& step) {
  std::string message;
  const int code = run_step(step, &message);
  int worst = 0;
  MPI_Allreduce(&code, &worst, 1, MPI_INT, MPI_MAX, comm);
  if (worst == 0) return;
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  const std::string all = gather_messages(comm, rank, size, code, message);
  throw CollectiveError(rank == 0 ? what + ": " + all : std::string(), worst == 1, rank == 0);
}

}  // namespace hpv
