// An analysis scalar that certifies a fixed-point computation before it runs: QErrorBound
// stands in for nldo::fixed::Q<F> in any scalar-generic template of the core (SerialChain,
// the observer, the CTC) and computes, for every value that template forms,
//   - an interval [lo, hi] holding the exact (real-number) value for every input in the input
//     intervals, and
//   - err, a bound on |Q<F> result - exact value| for those inputs,
// following the rounding rules Q<F> documents (nldo/fixed/q_type.hpp, q_math.hpp):
//   a + b, a - b, -a     exact in Q (no saturation): err adds;
//   a * b                one rounding to nearest (<= 1/2 LSB), none when a factor is an exact
//                        integer (+-1, 0, 2 ...): err = |a| eb + |b| ea + ea eb (+ 1/2 LSB);
//   a / b                one rounding (1/2 LSB); for |b| >= bmin > eb over the interval,
//                        err = (ea + |a| eb / bmin) / (bmin - eb) + 1/2 LSB; a divisor interval
//                        that can reach 0 gives an unbounded result (nothing is certified);
//   a > b                true only when it holds for every Q value in both intervals (so a
//                        pivot test that is not certain fails, as for a singular matrix);
//   from_double(c)       the exact rounding error |round(c 2^F) 2^-F - c| of that constant;
//   sin, cos             <= 1/2 + 2.3e-5 LSB of the function of the Q argument, plus the
//                        argument's own error (both have Lipschitz constant 1).
// Every result's worst magnitude max(|lo|, |hi|) + err is recorded: if the largest recorded
// magnitude is below the format's range 2^(31-F), no operation of the computation can saturate
// for any input in the intervals. Run with point intervals (lo == hi) it gives the rounding
// error bound at one state; run over boxes it certifies ranges (docs/fixed-point.md).
//
// The intervals use plain interval arithmetic (no correlation between operands, so over a box
// the bounds are conservative). Each endpoint and error is widened by a relative 2^-50 per
// operation so the double arithmetic of the analysis itself cannot under-estimate.
//
// The format, the recorded maximum and the operation count live in one global context, set
// by a QErrorBoundScope: off-line analysis only (tests, the design tool), single-threaded.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace nldo::analysis {

struct QErrorBoundContext {
  int frac_bits = 16;
  double lsb = 1.0 / 65536.0;   // 2^-F
  double max_magnitude = 0.0;   // largest max(|lo|, |hi|) + err of any result so far
  std::uint64_t operations = 0;  // results recorded
};

namespace detail {
inline QErrorBoundContext g_q_error_bound_context{};
}  // namespace detail

inline const QErrorBoundContext& q_error_bound_context() { return detail::g_q_error_bound_context; }

// Sets the analysed format Q<frac_bits> and clears the record; restores the previous context
// when it ends. Values must be created (and the template under analysis constructed) inside.
class QErrorBoundScope {
 public:
  explicit QErrorBoundScope(int frac_bits) : saved_(detail::g_q_error_bound_context) {
    QErrorBoundContext& c = detail::g_q_error_bound_context;
    c.frac_bits = frac_bits;
    c.lsb = std::ldexp(1.0, -frac_bits);
    c.max_magnitude = 0.0;
    c.operations = 0;
  }
  ~QErrorBoundScope() { detail::g_q_error_bound_context = saved_; }
  QErrorBoundScope(const QErrorBoundScope&) = delete;
  QErrorBoundScope& operator=(const QErrorBoundScope&) = delete;

  // The largest worst-case magnitude of any value formed since the scope began.
  double max_magnitude() const { return detail::g_q_error_bound_context.max_magnitude; }
  std::uint64_t operations() const { return detail::g_q_error_bound_context.operations; }
  // True when nothing formed since the scope began can reach the Q<F> range 2^(31-F).
  bool fits() const { return max_magnitude() < std::ldexp(1.0, 31 - detail::g_q_error_bound_context.frac_bits); }

 private:
  QErrorBoundContext saved_;
};

class QErrorBound {
 public:
  constexpr QErrorBound() = default;
  // Small integers (Scalar(0), Scalar(1)) are exact in every Q format.
  constexpr QErrorBound(int v) : lo_(v), hi_(v) {}  // NOLINT(google-explicit-constructor)
  // Eigen's fixed-size 2-vector forms its coefficients from an Index in product evaluators.
  constexpr QErrorBound(long v) : lo_(static_cast<double>(v)), hi_(static_cast<double>(v)) {}  // NOLINT
  // A constant converted to Q<F>: its exact rounding error (ties away from zero, as Q does).
  explicit QErrorBound(double v) : lo_(v), hi_(v) {
    const double lsb = detail::g_q_error_bound_context.lsb;
    err_ = std::fabs(std::round(v / lsb) * lsb - v);
    record();
  }
  // An input that can take any value in [lo, hi] and is already a Q value (error err, 0 for a
  // sensor sample: the computation is compared with exact arithmetic on the same Q input).
  static QErrorBound interval(double lo, double hi, double err = 0.0) {
    QErrorBound r;
    r.lo_ = lo;
    r.hi_ = hi;
    r.err_ = err;
    r.record();
    return r;
  }

  double lo() const { return lo_; }
  double hi() const { return hi_; }
  double err() const { return err_; }
  double magnitude() const { return std::fmax(std::fabs(lo_), std::fabs(hi_)); }
  // In LSB of the analysed format.
  double err_lsb() const { return err_ / detail::g_q_error_bound_context.lsb; }

  friend QErrorBound operator+(const QErrorBound& a, const QErrorBound& b) {
    return make(a.lo_ + b.lo_, a.hi_ + b.hi_, a.err_ + b.err_);
  }
  friend QErrorBound operator-(const QErrorBound& a, const QErrorBound& b) {
    return make(a.lo_ - b.hi_, a.hi_ - b.lo_, a.err_ + b.err_);
  }
  friend QErrorBound operator-(const QErrorBound& a) { return make(-a.hi_, -a.lo_, a.err_); }
  friend QErrorBound operator*(const QErrorBound& a, const QErrorBound& b) {
    const double p0 = a.lo_ * b.lo_, p1 = a.lo_ * b.hi_, p2 = a.hi_ * b.lo_, p3 = a.hi_ * b.hi_;
    const double lo = std::fmin(std::fmin(p0, p1), std::fmin(p2, p3));
    const double hi = std::fmax(std::fmax(p0, p1), std::fmax(p2, p3));
    const double rounding = a.exact_integer() || b.exact_integer() ? 0.0 : 0.5 * detail::g_q_error_bound_context.lsb;
    return make(lo, hi, a.magnitude() * b.err_ + b.magnitude() * a.err_ + a.err_ * b.err_ + rounding);
  }
  friend QErrorBound operator/(const QErrorBound& a, const QErrorBound& b) {
    const double inf = HUGE_VAL;
    const double b_min = b.lo_ > 0.0 ? b.lo_ : (b.hi_ < 0.0 ? -b.hi_ : 0.0);
    if (!(b_min > b.err_)) return make(-inf, inf, inf);
    const double p0 = a.lo_ / b.lo_, p1 = a.lo_ / b.hi_, p2 = a.hi_ / b.lo_, p3 = a.hi_ / b.hi_;
    const double lo = std::fmin(std::fmin(p0, p1), std::fmin(p2, p3));
    const double hi = std::fmax(std::fmax(p0, p1), std::fmax(p2, p3));
    const double err = (a.err_ + a.magnitude() * b.err_ / b_min) / (b_min - b.err_);
    return make(lo, hi, err + 0.5 * detail::g_q_error_bound_context.lsb);
  }
  friend bool operator>(const QErrorBound& a, const QErrorBound& b) { return a.lo_ - a.err_ > b.hi_ + b.err_; }
  // For a structure test on entries that are copies of one formed value (the SCARA solver's
  // pattern check): true when interval and error are the same.
  friend bool operator==(const QErrorBound& a, const QErrorBound& b) {
    return a.lo_ == b.lo_ && a.hi_ == b.hi_ && a.err_ == b.err_;
  }
  QErrorBound& operator/=(const QErrorBound& b) { return *this = *this / b; }
  QErrorBound& operator+=(const QErrorBound& b) { return *this = *this + b; }
  QErrorBound& operator-=(const QErrorBound& b) { return *this = *this - b; }
  QErrorBound& operator*=(const QErrorBound& b) { return *this = *this * b; }

  // sin of an argument anywhere in [lo, hi] with error err (used by sincos below).
  static QErrorBound sin_of(double lo, double hi, double err) { return make_sin(lo, hi, err); }

 private:
  static constexpr double kWiden = 8.881784197001252e-16;  // 2^-50

  bool exact_integer() const { return err_ == 0.0 && lo_ == hi_ && std::floor(lo_) == lo_; }

  static QErrorBound make(double lo, double hi, double err) {
    QErrorBound r;
    r.lo_ = lo - std::fabs(lo) * kWiden;
    r.hi_ = hi + std::fabs(hi) * kWiden;
    r.err_ = err + err * kWiden;
    r.record();
    return r;
  }

  // sin over [lo, hi]: the endpoints, and +-1 where the interval holds a crest or a trough.
  static QErrorBound make_sin(double lo, double hi, double err) {
    constexpr double kTwoPi = 6.28318530717958647692;
    constexpr double kHalfPi = 1.57079632679489661923;
    double s_lo = std::fmin(std::sin(lo), std::sin(hi)), s_hi = std::fmax(std::sin(lo), std::sin(hi));
    if (hi - lo >= kTwoPi) {
      s_lo = -1.0;
      s_hi = 1.0;
    } else {
      // The first crest (pi/2 + 2k pi) and trough (-pi/2 + 2k pi) at or above lo.
      const double crest = kHalfPi + kTwoPi * std::ceil((lo - kHalfPi) / kTwoPi);
      const double trough = -kHalfPi + kTwoPi * std::ceil((lo + kHalfPi) / kTwoPi);
      if (crest <= hi) s_hi = 1.0;
      if (trough <= hi) s_lo = -1.0;
    }
    // The double sin itself is within an ulp; widen by more than that, stay inside [-1, 1].
    QErrorBound r = make(s_lo - 4 * kWiden, s_hi + 4 * kWiden, err);
    r.lo_ = std::fmax(-1.0, r.lo_);
    r.hi_ = std::fmin(1.0, r.hi_);
    return r;
  }

  void record() const {
    QErrorBoundContext& c = detail::g_q_error_bound_context;
    c.max_magnitude = std::fmax(c.max_magnitude, magnitude() + err_);
    ++c.operations;
  }

  double lo_ = 0.0, hi_ = 0.0, err_ = 0.0;
};

struct QErrorBoundSinCos {
  QErrorBound sin, cos;
};

// Found by ADL from nldo::sin_cos (nldo/core/trig.hpp), as Q's own sincos is.
inline QErrorBoundSinCos sincos(const QErrorBound& x) {
  constexpr double kHalfPi = 1.57079632679489661923;
  const double err = x.err() + (0.5 + 2.3e-5) * detail::g_q_error_bound_context.lsb;
  return {QErrorBound::sin_of(x.lo(), x.hi(), err), QErrorBound::sin_of(x.lo() + kHalfPi, x.hi() + kHalfPi, err)};
}

}  // namespace nldo::analysis

namespace Eigen {

template <>
struct NumTraits<nldo::analysis::QErrorBound> : GenericNumTraits<nldo::analysis::QErrorBound> {
  using Real = nldo::analysis::QErrorBound;
  using NonInteger = nldo::analysis::QErrorBound;
  using Nested = nldo::analysis::QErrorBound;
  using Literal = nldo::analysis::QErrorBound;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 3,
    AddCost = 8,
    MulCost = 16
  };
};

}  // namespace Eigen
