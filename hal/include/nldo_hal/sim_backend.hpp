// The simulation backend: a plant behind the HAL, for the host simulator and the tests.
// Host-only (it calls whatever the plant calls, e.g. std::exp), but it allocates nothing and
// owns nothing heavy: the plant is the caller's, held by reference.
//
// Plant interface (a template parameter, no base class):
//   static constexpr int kDof;
//   state()  -> something with .q and .qd convertible to Vec<double, kDof> (rad or m, rad/s or m/s)
//   advance(const Vec<double, kDof>& torque, double period_s)  integrate one period under a
//            constant torque (N.m or N).
// host_sim's StickSlipPlant needs a one-line adapter for its substeps and external torque.
//
// Timing model: read() is the sampling instant. Each read() after the first (after
// configure()) first advances the plant by one period under the HELD torque (zero-order hold
// of the last write(), zero while disabled or after a fault), then samples. So the loop's
// k-th cycle sees the plant at t_k = k * period, exactly like a direct "measure, step, advance"
// loop (host_sim's studies). Time passes in every read(), also when a fault injection makes
// the sample missing or stale. now_us() = k * period_us.
//
// Measurement: q, qd of the plant (double) first pass through the Measurement chain (a
// template parameter: a callable `void(Vec<double, kDof>& q, Vec<double, kDof>& qd)` that adds
// what a real sensor adds -- encoder quantisation, noise, an offset; the default ExactMeasurement
// leaves them exact), then are converted to Scalar with Eigen's cast (round to nearest for
// fixed::Q). The torque command goes back to double with cast.
//
// Fault injection (tests): a few scheduled injections by sample index k (0 = the first read).
//   kNanSample      joint `joint` of q reads NaN, read() returns kOk (the loop must catch it).
//                   For a Scalar without NaN (fixed::Q), read() returns kMalformedInput
//                   instead (what a real backend's frame validation would do).
//   kStaleSample    the previous sample is returned again (same counter and timestamp), kOk.
//   kMissingSample  nothing arrives: read() returns kTimeout, the state is left unchanged.
//   kDeviceFault    the drive faults: the joint's kJointFault bit, read() returns
//                   kDeviceFault and the output torque is zero until reset_fault(); it latches
//                   (like a CiA 402 drive) even after the injection window ends.
//   kBusError       read() returns kBusError for `count` samples.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "nldo_hal/hal.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::hal {

enum class SimFault : std::uint8_t { kNanSample, kStaleSample, kMissingSample, kDeviceFault, kBusError };

struct SimInjection {
  SimFault kind = SimFault::kMissingSample;
  std::uint64_t first_sample = 0;  // sample index k of the first affected read()
  std::uint32_t count = 1;         // consecutive samples affected
  int joint = 0;                   // the joint (kNanSample, kDeviceFault)
};

// The identity measurement chain: the controller sees the plant's exact q and qd.
struct ExactMeasurement {
  template <class V>
  void operator()(V& /*q*/, V& /*qd*/) noexcept {}
};

struct SimBackendConfig {
  double period_s = 1e-3;  // sample period; must be a whole number of microseconds
  bool homed = true;       // false: every sample carries kJointNotHomed
  // Where the clock (sample index k, timestamp k x period) and the 32-bit sample counter start:
  // 0 for a run from power-on. Wrap-around tests start them just before a wrap. The index is
  // 64-bit (no wrap); the counter is modular, as on a real bus, and the loop compares it for
  // equality only.
  std::uint64_t first_sample_index = 0;
  std::uint32_t first_sample_counter = 0;
};

template <class Plant, class ScalarT = double, class Measurement = ExactMeasurement>
class SimBackend {
 public:
  using Scalar = ScalarT;
  static constexpr int kDof = Plant::kDof;
  using State = JointState<Scalar, kDof>;
  using Command = TorqueCommand<Scalar, kDof>;
  using PlantVector = Vec<double, kDof>;
  static constexpr int kMaxInjections = 8;

  explicit SimBackend(Plant& plant, const SimBackendConfig& config = {}, Measurement measurement = {})
      : plant_(plant), config_(config), measure_(measurement) {}

  // Schedules an injection; false if the table is full (kMaxInjections) or the joint is out of
  // range. Allowed at any time (tests schedule before or during the run).
  bool inject(const SimInjection& injection) {
    if (n_injections_ >= kMaxInjections || injection.joint < 0 || injection.joint >= kDof) return false;
    injections_[n_injections_++] = injection;
    return true;
  }
  void clear_injections() { n_injections_ = 0; }

  HalStatus configure() {
    const double us = config_.period_s * 1e6;
    if (!(config_.period_s > 0.0) || !(us <= 1e9) || std::fabs(us - std::round(us)) > 1e-6)
      return HalStatus::kInvalidConfig;
    period_us_ = static_cast<std::uint64_t>(std::llround(us));
    counters_ = HalCounters{};
    sample_index_ = config_.first_sample_index;
    sampled_once_ = false;
    counter_ = config_.first_sample_counter;
    held_.setZero();
    enabled_ = false;
    device_fault_ = false;
    configured_ = true;
    return HalStatus::kOk;
  }

  HalStatus enable() {
    if (!configured_) return HalStatus::kNotConfigured;
    if (device_fault_) return HalStatus::kDeviceFault;
    enabled_ = true;  // output stays at zero until the next write()
    return HalStatus::kOk;
  }

  HalStatus disable() noexcept {
    enabled_ = false;
    held_.setZero();
    return HalStatus::kOk;
  }

  HalStatus reset_fault() {
    if (!configured_) return HalStatus::kNotConfigured;
    if (active(SimFault::kDeviceFault, sample_index_)) return HalStatus::kDeviceFault;  // cause persists
    device_fault_ = false;
    return HalStatus::kOk;
  }

  HalStatus read(State& out) noexcept {
    if (!configured_) return HalStatus::kNotConfigured;
    if (sampled_once_) {
      plant_.advance(held_, config_.period_s);
      ++sample_index_;
    }
    sampled_once_ = true;
    ++counters_.reads;
    const std::uint64_t k = sample_index_;
    const SimInjection* dev = active(SimFault::kDeviceFault, k);
    if (dev != nullptr && !device_fault_) {
      device_fault_ = true;
      fault_joint_ = dev->joint;
      ++counters_.faults;
    }
    if (device_fault_) {
      held_.setZero();  // the drive cuts its output itself
      enabled_ = false;
      last_.status[fault_joint_] = static_cast<std::uint8_t>(last_.status[fault_joint_] | kJointFault);
      out = last_;
      return error(HalStatus::kDeviceFault);
    }
    if (active(SimFault::kBusError, k) != nullptr) {
      ++counters_.bus_errors;
      return error(HalStatus::kBusError);
    }
    if (active(SimFault::kMissingSample, k) != nullptr) {
      ++counters_.lost_samples;
      return error(HalStatus::kTimeout);
    }
    if (active(SimFault::kStaleSample, k) != nullptr) {
      ++counters_.stale_samples;  // a real backend may not know; the loop checks the counter
      out = last_;
      return HalStatus::kOk;
    }
    State s;
    PlantVector q = plant_.state().q, qd = plant_.state().qd;
    measure_(q, qd);
    s.q = q.template cast<Scalar>();
    s.qd = qd.template cast<Scalar>();
    const std::uint8_t bits = static_cast<std::uint8_t>(config_.homed ? kJointValid : (kJointValid | kJointNotHomed));
    for (int i = 0; i < kDof; ++i) s.status[i] = bits;
    s.timestamp_us = k * period_us_;
    s.sample_counter = ++counter_;
    if (const SimInjection* nan = active(SimFault::kNanSample, k)) {
      if constexpr (std::numeric_limits<Scalar>::has_quiet_NaN) {
        s.q(nan->joint) = std::numeric_limits<Scalar>::quiet_NaN();
      } else {
        ++counters_.malformed;
        return error(HalStatus::kMalformedInput);
      }
    }
    last_ = s;
    out = s;
    return HalStatus::kOk;
  }

  HalStatus write(const Command& command) noexcept {
    if (!configured_) return HalStatus::kNotConfigured;
    ++counters_.writes;
    const PlantVector requested = command.torque.template cast<double>();  // as the studies convert
    PlantVector tau = PlantVector::Zero();
    bool finite = true;
    for (int i = 0; i < kDof; ++i) {
      if (!std::isfinite(requested(i))) finite = false;
      if (enabled_ && !device_fault_ && ((command.enable_mask >> i) & 1u) != 0u) tau(i) = requested(i);
    }
    if (!finite) {
      held_.setZero();
      ++counters_.malformed;
      ++counters_.write_errors;
      return HalStatus::kMalformedInput;
    }
    held_ = tau;
    return HalStatus::kOk;
  }

  std::uint64_t now_us() const noexcept { return sample_index_ * period_us_; }
  const HalCounters& counters() const { return counters_; }

  // For tests: the torque the plant is integrating now (after masks, enable and faults).
  const PlantVector& applied_torque() const { return held_; }
  bool enabled() const { return enabled_; }
  bool configured() const { return configured_; }
  std::uint64_t sample_index() const { return sample_index_; }
  Measurement& measurement() { return measure_; }
  const Plant& plant() const { return plant_; }

 private:
  const SimInjection* active(SimFault kind, std::uint64_t k) const noexcept {
    for (int i = 0; i < n_injections_; ++i) {
      const SimInjection& j = injections_[i];
      if (j.kind == kind && k >= j.first_sample && k - j.first_sample < j.count) return &j;
    }
    return nullptr;
  }
  HalStatus error(HalStatus s) noexcept {
    ++counters_.read_errors;
    return s;
  }

  Plant& plant_;
  SimBackendConfig config_;
  Measurement measure_;
  std::uint64_t period_us_ = 0;
  HalCounters counters_{};
  SimInjection injections_[kMaxInjections] = {};
  int n_injections_ = 0;
  std::uint64_t sample_index_ = 0;
  bool sampled_once_ = false;
  std::uint32_t counter_ = 0;
  State last_{};
  PlantVector held_ = PlantVector::Zero();  // zero-order hold, N.m or N
  bool configured_ = false;
  bool enabled_ = false;
  bool device_fault_ = false;
  int fault_joint_ = 0;
};

}  // namespace nldo::hal
