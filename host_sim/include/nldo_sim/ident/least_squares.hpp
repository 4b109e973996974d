// Recursive least squares (Astrom & Wittenmark) on a vector measurement y = Phi theta + e,
// Phi in R^{2 x NP}, and the batch least-squares solution of the same rows (cross-check and
// condition number). Fixed sizes only (no heap).
//
// RLS, per sample: P <- P / lambda (forgetting, skipped while trace P exceeds trace_cap: no
// covariance wind-up when the excitation stops), then each of the two rows phi^T as a scalar
// update
//     k = P phi / (1 + phi^T P phi),  theta <- theta + k (y - phi^T theta),
//     P <- (I - k phi^T) P (I - k phi^T)^T + k k^T          (Joseph form, unit weight)
// followed by P <- (P + P^T) / 2. The Joseph form keeps P positive semi-definite under
// rounding (the short form P - k phi^T P does not once P is small); the symmetrisation removes
// the remaining asymmetry. A row whose update would make theta or P non-finite, or a diagonal
// of P non-positive, is rejected (state unchanged) and counted. With lambda = 1 the result is
// the regularised batch solution (A^T A + P0^-1) theta = A^T b + P0^-1 theta0 (tested).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include <cmath>
#include <cstdint>
#include <limits>

namespace nldo::sim::ident {

template <int NP>
class RecursiveLeastSquares {
 public:
  using Vector = Eigen::Matrix<double, NP, 1>;
  using Matrix = Eigen::Matrix<double, NP, NP>;
  using Rows = Eigen::Matrix<double, 2, NP>;

  struct Config {
    double lambda = 1.0;             // forgetting factor, (0, 1]
    double initial_covariance = 1e4; // P0 = p0 I
    Vector initial_theta = Vector::Zero();
    double trace_cap = 0.0;          // 0: NP * p0
  };

  struct Counters {
    std::uint64_t rows = 0;           // accepted scalar updates
    std::uint64_t rejected_rows = 0;  // non-finite input or update
    std::uint64_t forgetting_skipped = 0;
  };

  RecursiveLeastSquares() { reset(Config{}); }
  explicit RecursiveLeastSquares(const Config& c) { reset(c); }

  void reset(const Config& c) {
    config_ = c;
    theta_ = c.initial_theta;
    p_ = c.initial_covariance * Matrix::Identity();
    cap_ = c.trace_cap > 0.0 ? c.trace_cap : NP * c.initial_covariance;
    counters_ = Counters{};
  }

  // One sample (two rows). Returns false if a row was rejected.
  bool update(const Rows& phi, const Eigen::Vector2d& y) {
    if (config_.lambda < 1.0) {
      if (p_.trace() / config_.lambda <= cap_) p_ /= config_.lambda;
      else ++counters_.forgetting_skipped;
    }
    bool ok = true;
    for (int r = 0; r < 2; ++r) ok = update_row(phi.row(r).transpose(), y(r)) && ok;
    return ok;
  }

  const Vector& theta() const { return theta_; }
  const Matrix& covariance() const { return p_; }
  const Counters& counters() const { return counters_; }

 private:
  bool update_row(const Vector& phi, double y) {
    if (!phi.allFinite() || !std::isfinite(y)) {
      ++counters_.rejected_rows;
      return false;
    }
    const Vector pphi = p_ * phi;
    const double denom = 1.0 + phi.dot(pphi);  // >= 1 for P >= 0
    const Vector k = pphi / denom;
    const Vector theta = theta_ + k * (y - phi.dot(theta_));
    const Matrix a = Matrix::Identity() - k * phi.transpose();
    Matrix p = a * p_ * a.transpose() + k * k.transpose();
    p = 0.5 * (p + p.transpose()).eval();
    if (!(denom >= 1.0) || !theta.allFinite() || !p.allFinite() || !(p.diagonal().minCoeff() > 0.0)) {
      ++counters_.rejected_rows;
      return false;
    }
    theta_ = theta;
    p_ = p;
    ++counters_.rows;
    return true;
  }

  Config config_{};
  Vector theta_ = Vector::Zero();
  Matrix p_ = Matrix::Identity();
  double cap_ = 0.0;
  Counters counters_{};
};

// Batch least squares through the normal equations, with Jacobi (column) equilibration:
// D = diag(A^T A)^-1/2, solve (D A^T A D) x = D A^T b, theta = D x. The equilibration makes
// the reported condition number independent of the parameters' units.
template <int NP>
class BatchLeastSquares {
 public:
  using Vector = Eigen::Matrix<double, NP, 1>;
  using Matrix = Eigen::Matrix<double, NP, NP>;
  using Rows = Eigen::Matrix<double, 2, NP>;

  void add(const Rows& phi, const Eigen::Vector2d& y) {
    ata_.noalias() += phi.transpose() * phi;
    atb_.noalias() += phi.transpose() * y;
    btb_ += y.squaredNorm();
    rows_ += 2;
  }
  // Adds the RLS prior P0^-1 (theta - theta0) to compare with RLS at lambda = 1.
  void add_prior(double initial_covariance, const Vector& theta0) {
    ata_ += Matrix::Identity() / initial_covariance;
    atb_ += theta0 / initial_covariance;
  }

  struct Solution {
    bool ok = false;
    Vector theta = Vector::Zero();
    Matrix inverse_normal = Matrix::Zero();  // (A^T A)^-1
    double condition = 0.0;                  // of the equilibrated A (sqrt of that of A^T A)
    double residual_sum_squares = 0.0;
    long rows = 0;
  };

  Solution solve() const {
    Solution s;
    s.rows = rows_;
    const Vector d2 = ata_.diagonal();
    s.condition = std::numeric_limits<double>::infinity();  // a zero column: not identifiable
    if (rows_ < NP || !(d2.minCoeff() > 0.0) || !ata_.allFinite()) return s;
    const Vector d = d2.cwiseSqrt().cwiseInverse();
    const Matrix c = d.asDiagonal() * ata_ * d.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Matrix> eig(c, Eigen::EigenvaluesOnly);
    const double lmin = eig.eigenvalues()(0), lmax = eig.eigenvalues()(NP - 1);
    s.condition = lmin > 0.0 ? std::sqrt(lmax / lmin) : std::numeric_limits<double>::infinity();
    const Eigen::LDLT<Matrix> ldlt(c);
    if (ldlt.info() != Eigen::Success || !(lmin > 0.0)) return s;
    const Vector x = ldlt.solve(d.asDiagonal() * atb_);
    s.theta = d.asDiagonal() * x;
    s.inverse_normal = d.asDiagonal() * ldlt.solve(Matrix::Identity()) * d.asDiagonal();
    // RSS = b^T b - 2 theta^T A^T b + theta^T A^T A theta
    s.residual_sum_squares = std::max(0.0, btb_ - 2.0 * s.theta.dot(atb_) + s.theta.dot(ata_ * s.theta));
    s.ok = s.theta.allFinite();
    return s;
  }

  const Matrix& normal_matrix() const { return ata_; }

 private:
  Matrix ata_ = Matrix::Zero();
  Vector atb_ = Vector::Zero();
  double btb_ = 0.0;
  long rows_ = 0;
};

}  // namespace nldo::sim::ident
