// The trainer's gradient reducer: the policy that decides where a step's shards run and how their gradients are
// added up. `LocalReducer` (the default) runs every shard in this process; freemo/distributed/mpi_reducer.hpp spreads
// them over MPI ranks. Either way the sum is the same left-to-right fold over the shards in a fixed order
// (c = 1 shards, then c = 0 shards, each in shard order), so the trained model depends on the shard count only, not
// on the threads, the ranks or the network.
//
// A reducer is a copyable value with:
//   rank(), ranks()                         this process's place among the processes that train one model
//   all_gather(data, offsets)               every rank fills its block data[offsets[r], offsets[r + 1]); afterwards
//                                           every rank holds every block (in place)
//   ordered_sum(local, owner, out, threads) out[i] = (((0 + t_0[i]) + t_1[i]) + ...) over the terms t_0, t_1, ... in
//                                           order, where term t lives on rank owner[t] and `local` lists this rank's
//                                           terms in order; every rank receives the whole of `out`
//   broadcast(data, root)                   every rank receives root's `data`
// for float and double spans. Rank r runs the shards [S r / N, S (r + 1) / N) of each mode's S shards (N ranks).
#pragma once

#include <algorithm>
#include <concepts>
#include <cstddef>
#include <cstdlib>
#include <span>
#include <string>
#include <type_traits>

#include "freemo/core/error.hpp"
#include "freemo/model/parallel.hpp"

namespace freemo::model {

template <class R, class T>
concept GradientReducerFor = std::copy_constructible<R> &&
    requires(R& r, const R& cr, std::span<T> data, std::span<const std::size_t> sizes,
             std::span<const T* const> terms, std::size_t n) {
      { cr.rank() } -> std::convertible_to<std::size_t>;
      { cr.ranks() } -> std::convertible_to<std::size_t>;
      r.all_gather(data, sizes);
      r.ordered_sum(terms, sizes, data, n);
      r.broadcast(data, n);
    };

/// The contract, checked with one readable message per missing piece (for a static_assert).
template <class R, class T>
constexpr bool check_gradient_reducer() {
  static_assert(std::copy_constructible<R>, "GradientReducer: the reducer must be copyable (the trainer holds a copy)");
  static_assert(requires(const R& r) { { r.rank() } -> std::convertible_to<std::size_t>; },
                "GradientReducer: needs `std::size_t rank() const` (this process's rank, from 0)");
  static_assert(requires(const R& r) { { r.ranks() } -> std::convertible_to<std::size_t>; },
                "GradientReducer: needs `std::size_t ranks() const` (the number of processes training one model)");
  static_assert(requires(R& r, std::span<T> d, std::span<const std::size_t> o) { r.all_gather(d, o); },
                "GradientReducer: needs `all_gather(std::span<T> data, std::span<const std::size_t> offsets)` "
                "(rank r's block data[offsets[r], offsets[r+1]) to every rank, in place)");
  static_assert(requires(R& r, std::span<const T* const> l, std::span<const std::size_t> owner, std::span<T> out,
                         std::size_t threads) { r.ordered_sum(l, owner, out, threads); },
                "GradientReducer: needs `ordered_sum(std::span<const T* const> local, std::span<const std::size_t> "
                "owner, std::span<T> out, std::size_t threads)` (the terms' sum in their order, on every rank)");
  static_assert(requires(R& r, std::span<T> d, std::size_t root) { r.broadcast(d, root); },
                "GradientReducer: needs `broadcast(std::span<T> data, std::size_t root)`");
  return GradientReducerFor<R, T>;
}

/// The shards [first, last) of `shards` that rank `rank` of `ranks` runs.
struct ShardRange {
  std::size_t first = 0, last = 0;
};
inline ShardRange shards_of_rank(std::size_t shards, std::size_t rank, std::size_t ranks) {
  return {shards * rank / ranks, shards * (rank + 1) / ranks};
}
/// The rank that runs shard s of `shards` (the inverse of shards_of_rank; ranks <= shards).
inline std::size_t rank_of_shard(std::size_t s, std::size_t shards, std::size_t ranks) {
  std::size_t r = 0;
  while (r + 1 < ranks && shards_of_rank(shards, r + 1, ranks).first <= s) ++r;
  return r;
}

/// One process: every shard here, the sum on the trainer's threads (each thread a range of the parameters).
struct LocalReducer {
  [[nodiscard]] std::size_t rank() const { return 0; }
  [[nodiscard]] std::size_t ranks() const { return 1; }

  template <class T>
  void all_gather(std::span<T>, std::span<const std::size_t>) {}  // one rank: its block is the whole

  template <class T>
  void ordered_sum(std::span<const T* const> local, std::span<const std::size_t> owner, std::span<T> out,
                   std::size_t threads) {
    if (local.size() != owner.size())
      throw value_error("LocalReducer::ordered_sum: " + std::to_string(owner.size()) + " terms, " +
                        std::to_string(local.size()) + " of them here (one process holds them all)");
    const std::size_t n = out.size(), parts = std::max<std::size_t>(1, threads);
    train_detail::parallel_for(parts, threads, [&](std::size_t p) {
      const std::size_t a = n * p / parts, b = n * (p + 1) / parts;
      std::fill(out.begin() + static_cast<std::ptrdiff_t>(a), out.begin() + static_cast<std::ptrdiff_t>(b), T(0));
      for (const T* src : local)
        for (std::size_t i = a; i < b; ++i) out[i] += src[i];
    });
  }

  template <class T>
  void broadcast(std::span<T>, std::size_t) {}
};

/// Whether this process was started by an MPI launcher (mpirun, mpiexec, srun with PMI/PMIx): the variables Open MPI,
/// MPICH, Intel MPI and Slurm's PMI set for the processes they start. A process that was not trains alone.
inline bool launched_by_mpi() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE", "MPI_LOCALNRANKS"})
    if (std::getenv(name)) return true;
  return false;
}

}  // namespace freemo::model
