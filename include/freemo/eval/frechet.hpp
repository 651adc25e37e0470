// The Fréchet distance between two Gaussians fitted to feature sets: the core of FGD (Yoon et al. 2020, "Speech
// gesture generation from the trimodal context"; pytorch-fid `calculate_frechet_distance`, as DiffGesture and EMAGE
// use it).
//
//   FD = ||mu_1 - mu_2||^2 + Tr(S_1 + S_2 - 2 (S_1 S_2)^{1/2})
//
// mu and S are the mean and the unbiased covariance (numpy.cov(rowvar=False), divisor N - 1) of N feature rows.
// Tr((S_1 S_2)^{1/2}) is computed without a non-symmetric matrix square root: with A = S_1^{1/2} (symmetric, from
// the eigen-decomposition of S_1), S_1 S_2 is similar to A S_2 A, which is symmetric positive semi-definite, so the
// trace is the sum of the square roots of A S_2 A's eigenvalues (negative round-off values clamped to 0). This is
// exact for the PSD matrices covariances are, needs no eps regularisation (pytorch-fid adds eps I only when scipy's
// sqrtm fails) and gives the same value as pytorch-fid up to round-off. Computed in double whatever T is.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/eval/motion_input.hpp"

namespace freemo::eval {

/// Mean and covariance of a set of feature rows.
struct GaussianStats {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};

/// Mean and unbiased covariance of `features` (N, F), N >= 2.
template <class T>
GaussianStats gaussian_stats(const Tensor<T>& features) {
  const char* who = "freemo::eval::gaussian_stats";
  require_shape(who, "features", features, {0, 0});
  require_finite(who, "features", features);
  const std::size_t n = features.shape()[0], f = features.shape()[1];
  if (n < 2) throw shape_error(std::string(who) + ": needs at least 2 feature rows, got " + std::to_string(n));
  Eigen::MatrixXd x(n, f);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < f; ++j) x(i, j) = double(features(i, j));
  GaussianStats s;
  s.mean = x.colwise().mean().transpose();
  const Eigen::MatrixXd c = x.rowwise() - s.mean.transpose();
  s.cov = (c.transpose() * c) / double(n - 1);
  return s;
}

/// Fréchet distance between two Gaussians (see the top of this file).
inline double frechet_distance(const GaussianStats& a, const GaussianStats& b) {
  const char* who = "freemo::eval::frechet_distance";
  const auto f = a.mean.size();
  if (b.mean.size() != f || a.cov.rows() != f || a.cov.cols() != f || b.cov.rows() != f || b.cov.cols() != f)
    throw shape_error(std::string(who) + ": the two Gaussians have different or inconsistent sizes (" +
                      std::to_string(a.mean.size()) + " and " + std::to_string(b.mean.size()) + " features)");
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ea(a.cov);
  if (ea.info() != Eigen::Success) throw value_error(std::string(who) + ": eigen-decomposition failed");
  // plain loops for the clamp and root (Eigen's vectorised max/sqrt trips GCC 12's AVX-512 header bug 105593)
  Eigen::VectorXd la(f);
  for (Eigen::Index i = 0; i < f; ++i) la(i) = std::sqrt(std::max(ea.eigenvalues()(i), 0.0));
  const Eigen::MatrixXd root = ea.eigenvectors() * la.asDiagonal() * ea.eigenvectors().transpose();
  Eigen::MatrixXd m = root * b.cov * root;
  m = (m + m.transpose()) / 2;  // symmetric up to round-off; make it exactly so for the solver
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> em(m, Eigen::EigenvaluesOnly);
  if (em.info() != Eigen::Success) throw value_error(std::string(who) + ": eigen-decomposition failed");
  double tr_sqrt = 0;
  for (Eigen::Index i = 0; i < f; ++i) tr_sqrt += std::sqrt(std::max(em.eigenvalues()(i), 0.0));
  const double d = (a.mean - b.mean).squaredNorm() + a.cov.trace() + b.cov.trace() - 2 * tr_sqrt;
  return std::max(d, 0.0);
}

/// Fréchet distance between the Gaussians of two feature sets (N_1, F) and (N_2, F).
template <class T>
double frechet_distance(const Tensor<T>& features_a, const Tensor<T>& features_b) {
  return frechet_distance(gaussian_stats(features_a), gaussian_stats(features_b));
}

}  // namespace freemo::eval
