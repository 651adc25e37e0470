// Data-parallel training over MPI: the trainer's gradient reducer (model/gradient_reducer.hpp) on an MPI
// communicator, and the few pieces of a run that MPI decides (who launched us, a clean start, a stop that takes every
// rank down). Needs <mpi.h> and MPI::MPI_CXX (CMake: freemo::mpi, built when FREEMO_MPI is on).
//
// The sum is the trainer's fixed left-to-right fold, not MPI_Allreduce (whose order, and so whose rounding, depends
// on the rank count and the implementation): the parameters are cut into chunks, each chunk into one range per rank;
// an all-to-all brings every rank the slices of every shard's gradient for its range, the rank folds them in shard
// order, and an all-gather returns every folded range to every rank. Per step each rank sends
// (its shards' gradients) x (N - 1) / N and receives the folded gradient x (N - 1) / N: with one shard per mode per
// rank, 3 x (N - 1) / N of the gradient's bytes, against 2 x (N - 1) / N for a ring all-reduce.
#pragma once

// The C API only: Open MPI's and MPICH's deprecated C++ bindings are left out (they slow every compile, and warn
// under -Wextra).
#ifndef OMPI_SKIP_MPICXX
#define OMPI_SKIP_MPICXX 1
#endif
#ifndef MPICH_SKIP_MPICXX
#define MPICH_SKIP_MPICXX 1
#endif
#include <mpi.h>

#include <algorithm>
#include <climits>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/model/gradient_reducer.hpp"

namespace freemo::distributed {

/// An MPI call failed (the message names the call and MPI's own text).
class mpi_error : public error {
 public:
  using error::error;
};

namespace mpi_detail {

inline void check(int code, const char* call) {
  if (code == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(code, text, &length);
  throw mpi_error(std::string(call) + " failed: " + std::string(text, static_cast<std::size_t>(length)));
}

template <class T>
MPI_Datatype datatype() {
  if constexpr (std::is_same_v<T, float>)
    return MPI_FLOAT;
  else if constexpr (std::is_same_v<T, double>)
    return MPI_DOUBLE;
  else if constexpr (std::is_same_v<T, char>)
    return MPI_CHAR;
  else if constexpr (std::is_same_v<T, std::uint64_t>)
    return MPI_UINT64_T;
  else
    static_assert(sizeof(T) == 0, "MpiReducer: float, double, char or std::uint64_t only");
}

inline int as_int(std::size_t n, const char* what) {
  if (n > static_cast<std::size_t>(INT_MAX))
    throw value_error(std::string("MpiReducer: ") + what + " of " + std::to_string(n) + " elements is over MPI's " +
                      std::to_string(INT_MAX));
  return static_cast<int>(n);
}

}  // namespace mpi_detail

/// The gradient reducer on an MPI communicator (MPI_COMM_WORLD by default). Collective: every rank of the
/// communicator calls the same methods in the same order. `chunk` bounds the elements folded per round (memory:
/// about (terms + 1) x chunk / N elements per rank).
class MpiReducer {
 public:
  explicit MpiReducer(MPI_Comm comm = MPI_COMM_WORLD, std::size_t chunk = std::size_t(1) << 20)
      : comm_(comm), chunk_(std::max<std::size_t>(chunk, 1)) {
    int r = 0, n = 0;
    mpi_detail::check(MPI_Comm_rank(comm_, &r), "MPI_Comm_rank");
    mpi_detail::check(MPI_Comm_size(comm_, &n), "MPI_Comm_size");
    rank_ = static_cast<std::size_t>(r);
    ranks_ = static_cast<std::size_t>(n);
  }

  [[nodiscard]] std::size_t rank() const { return rank_; }
  [[nodiscard]] std::size_t ranks() const { return ranks_; }
  [[nodiscard]] MPI_Comm communicator() const { return comm_; }
  /// Bytes this rank sent and received through the collectives so far (for measuring a step's traffic).
  [[nodiscard]] std::uint64_t bytes_sent() const { return *sent_; }
  [[nodiscard]] std::uint64_t bytes_received() const { return *received_; }

  template <class T>
  void all_gather(std::span<T> data, std::span<const std::size_t> offsets) {
    if (offsets.size() != ranks_ + 1 || offsets.back() != data.size())
      throw value_error("MpiReducer::all_gather: " + std::to_string(offsets.size()) + " offsets for " +
                        std::to_string(ranks_) + " ranks over " + std::to_string(data.size()) + " elements");
    std::vector<int> counts(ranks_), displs(ranks_);
    for (std::size_t r = 0; r < ranks_; ++r) {
      counts[r] = mpi_detail::as_int(offsets[r + 1] - offsets[r], "a gathered block");
      displs[r] = mpi_detail::as_int(offsets[r], "a gathered buffer");
    }
    mpi_detail::check(MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, data.data(), counts.data(), displs.data(),
                                     mpi_detail::datatype<T>(), comm_),
                      "MPI_Allgatherv");
    const std::size_t mine = offsets[rank_ + 1] - offsets[rank_];
    *sent_ += mine * sizeof(T) * (ranks_ - 1);
    *received_ += (data.size() - mine) * sizeof(T);
  }

  template <class T>
  void ordered_sum(std::span<const T* const> local, std::span<const std::size_t> owner, std::span<T> out,
                   std::size_t /*threads: the fold of one rank's range is memory-bound and short*/) {
    const std::size_t N = ranks_, terms = owner.size();
    std::vector<std::size_t> per_rank(N, 0), index(terms);  // index: term t's place among its rank's terms
    for (std::size_t t = 0; t < terms; ++t) {
      if (owner[t] >= N) throw value_error("MpiReducer::ordered_sum: a term on rank " + std::to_string(owner[t]));
      index[t] = per_rank[owner[t]]++;
    }
    if (per_rank[rank_] != local.size())
      throw value_error("MpiReducer::ordered_sum: rank " + std::to_string(rank_) + " holds " +
                        std::to_string(local.size()) + " terms, the owners say " + std::to_string(per_rank[rank_]));
    std::vector<int> scount(N), sdispl(N), rcount(N), rdispl(N), gcount(N), gdispl(N);
    for (std::size_t c0 = 0; c0 < out.size(); c0 += chunk_) {
      const std::size_t len = std::min(chunk_, out.size() - c0);
      auto lo = [&](std::size_t r) { return len * r / N; };
      // To rank q: each of this rank's terms' slice of q's range, term after term.
      std::vector<T>& send = buffers<T>().send;
      std::vector<T>& receive = buffers<T>().receive;
      send.resize(local.size() * len);
      std::size_t at = 0;
      for (std::size_t q = 0; q < N; ++q) {
        sdispl[q] = static_cast<int>(at);
        for (const T* term : local)
          at = static_cast<std::size_t>(std::copy(term + c0 + lo(q), term + c0 + lo(q + 1), send.data() + at) -
                                        send.data());
        scount[q] = mpi_detail::as_int(at - static_cast<std::size_t>(sdispl[q]), "a chunk");
      }
      const std::size_t mine = lo(rank_ + 1) - lo(rank_);
      at = 0;
      for (std::size_t p = 0; p < N; ++p) {
        rdispl[p] = static_cast<int>(at);
        rcount[p] = mpi_detail::as_int(per_rank[p] * mine, "a chunk");
        at += per_rank[p] * mine;
      }
      receive.resize(at);
      mpi_detail::check(MPI_Alltoallv(send.data(), scount.data(), sdispl.data(), mpi_detail::datatype<T>(),
                                      receive.data(), rcount.data(), rdispl.data(), mpi_detail::datatype<T>(), comm_),
                        "MPI_Alltoallv");
      // The fold of this rank's range, in the terms' order.
      T* dst = out.data() + c0 + lo(rank_);
      std::fill(dst, dst + mine, T(0));
      const T* recv = receive.data();
      for (std::size_t t = 0; t < terms; ++t) {
        const T* src = recv + rdispl[owner[t]] + index[t] * mine;
        for (std::size_t i = 0; i < mine; ++i) dst[i] += src[i];
      }
      for (std::size_t q = 0; q < N; ++q) {
        gcount[q] = static_cast<int>(lo(q + 1) - lo(q));
        gdispl[q] = static_cast<int>(lo(q));
      }
      mpi_detail::check(MPI_Allgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, out.data() + c0, gcount.data(),
                                       gdispl.data(), mpi_detail::datatype<T>(), comm_),
                        "MPI_Allgatherv");
      *sent_ += (local.size() * (len - mine) + mine * (N - 1)) * sizeof(T);
      *received_ += ((at - per_rank[rank_] * mine) + (len - mine)) * sizeof(T);
    }
  }

  template <class T>
  void broadcast(std::span<T> data, std::size_t root) {
    for (std::size_t c0 = 0; c0 < data.size(); c0 += chunk_) {
      const std::size_t len = std::min(chunk_, data.size() - c0);
      mpi_detail::check(MPI_Bcast(data.data() + c0, mpi_detail::as_int(len, "a broadcast"), mpi_detail::datatype<T>(),
                                  static_cast<int>(root), comm_),
                        "MPI_Bcast");
      (rank_ == root ? *sent_ : *received_) += len * sizeof(T) * (rank_ == root ? ranks_ - 1 : 1);
    }
  }

 private:
  MPI_Comm comm_;
  std::size_t chunk_;
  std::size_t rank_ = 0, ranks_ = 1;
  template <class T>
  struct Buffers {
    std::vector<T> send, receive;  // kept between steps: no allocation once they have grown
  };
  template <class T>
  Buffers<T>& buffers() {
    if constexpr (std::is_same_v<T, float>)
      return float_buffers_;
    else
      return double_buffers_;
  }
  Buffers<float> float_buffers_;
  Buffers<double> double_buffers_;
  // Traffic counters shared by the copies of one reducer (the trainer holds a copy of the caller's).
  std::shared_ptr<std::uint64_t> sent_ = std::make_shared<std::uint64_t>(0),
                                 received_ = std::make_shared<std::uint64_t>(0);
};

/// MPI_Init_thread / MPI_Finalize for a program whose worker threads never call MPI (MPI_THREAD_FUNNELED).
class MpiSession {
 public:
  MpiSession() : MpiSession(nullptr, nullptr) {}
  MpiSession(int* argc, char*** argv) {
    int provided = 0;
    mpi_detail::check(MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);  // errors as exceptions with MPI's message
  }
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  ~MpiSession() { MPI_Finalize(); }
};

/// Every rank's `text`, in rank order, on every rank (collective).
inline std::vector<std::string> all_texts(const std::string& text, MPI_Comm comm = MPI_COMM_WORLD) {
  int n = 0;
  mpi_detail::check(MPI_Comm_size(comm, &n), "MPI_Comm_size");
  std::vector<std::uint64_t> lengths(static_cast<std::size_t>(n));
  std::uint64_t mine = text.size();
  mpi_detail::check(MPI_Allgather(&mine, 1, MPI_UINT64_T, lengths.data(), 1, MPI_UINT64_T, comm), "MPI_Allgather");
  std::vector<int> counts(lengths.size()), displs(lengths.size());
  std::size_t total = 0;
  for (std::size_t r = 0; r < lengths.size(); ++r) {
    counts[r] = mpi_detail::as_int(lengths[r], "a text");
    displs[r] = mpi_detail::as_int(total, "the texts");
    total += lengths[r];
  }
  std::string all(total, '\0');
  mpi_detail::check(MPI_Allgatherv(text.data(), static_cast<int>(text.size()), MPI_CHAR, all.data(), counts.data(),
                                   displs.data(), MPI_CHAR, comm),
                    "MPI_Allgatherv");
  std::vector<std::string> out;
  for (std::size_t r = 0; r < lengths.size(); ++r)
    out.push_back(all.substr(static_cast<std::size_t>(displs[r]), lengths[r]));
  return out;
}

/// Stops every rank of `comm` now (MPI_Abort): for a failure on one rank that the others, waiting in a collective,
/// cannot see. The launcher ends the other ranks within seconds.
[[noreturn]] inline void abort_all(int status, MPI_Comm comm = MPI_COMM_WORLD) {
  MPI_Abort(comm, status);
  std::_Exit(status);  // MPI_Abort does not return; this keeps [[noreturn]] honest if it ever does
}

}  // namespace freemo::distributed
