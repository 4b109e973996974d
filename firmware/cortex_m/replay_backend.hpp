// A HAL backend (nldo_hal/hal.hpp) that replays a recorded sample sequence compiled into the
// image: the bare-metal firmware runs the real ControlLoop -> JointController step on it under
// QEMU, and its host twin runs the same code on the same samples, so the two output digests
// must be identical bit for bit. Samples are Q16.16 raw integers, exact in float, double and
// Q16.16, so every scalar type sees the same input. Allocation-free, noexcept on the hot path.
//
// Clock: one sample per read(), timestamp k * period_us; now_us() is the time of the newest
// sample (the loop's age check sees a fresh sample every cycle). After the last sample each
// read() returns kTimeout and the clock still advances one period (time passes, no sample
// comes), so the loop faults on the sample age (kSensorTimeout), as a drive going silent
// would make it. The cause cannot go away: reset_fault() is refused from then on, and
// configure() replays the recording from its start.
#pragma once

#include <cstdint>

#include "nldo/fixed.hpp"
#include "nldo_hal/hal.hpp"
#include "nldo_hal/joint_io.hpp"

namespace nldo::fw {

// raw / 2^16 in the working scalar, exactly (|raw| < 2^24: exact in float; in Q<F>, F >= 16,
// raw * 2^(F-16), exact while that fits in int32: recording_fits<Scalar> checks a recording).
template <class Scalar>
Scalar from_q16_raw(std::int32_t raw) noexcept {
  if constexpr (fixed::is_q_v<Scalar>) {
    static_assert(Scalar::kFracBits >= 16, "the recording is Q16.16: a coarser Q would round it");
    return Scalar::from_raw(raw * (std::int32_t{1} << (Scalar::kFracBits - 16)));
  } else {
    return static_cast<Scalar>(raw) * static_cast<Scalar>(1.0f / 65536.0f);
  }
}

// Whether every sample of a recording converts exactly (no overflow) to Scalar.
template <class Scalar, int Samples, int N>
constexpr bool recording_fits(const std::int32_t (&raw)[Samples][N]) noexcept {
  if constexpr (fixed::is_q_v<Scalar>) {
    constexpr std::int64_t kScale = std::int64_t{1} << (Scalar::kFracBits - 16);
    for (const auto& row : raw)
      for (const std::int32_t v : row)
        if (v * kScale > INT32_MAX || v * kScale < INT32_MIN) return false;
  }
  return true;
}

template <class Scalar_, int N>
class ReplayBackend {
 public:
  using Scalar = Scalar_;
  static constexpr int kDof = N;
  using State = hal::JointState<Scalar, N>;
  using Command = hal::TorqueCommand<Scalar, N>;

  ReplayBackend(const std::int32_t (*q_raw)[N], const std::int32_t (*qd_raw)[N], int samples,
                std::uint32_t period_us) noexcept
      : q_raw_(q_raw), qd_raw_(qd_raw), samples_(samples), period_us_(period_us) {}

  hal::HalStatus configure() noexcept {
    counters_ = hal::HalCounters{};
    next_ = 0;
    now_us_ = 0;
    configured_ = true;
    return hal::HalStatus::kOk;
  }
  hal::HalStatus enable() noexcept {
    if (!configured_) return hal::HalStatus::kNotConfigured;
    enabled_ = true;
    return hal::HalStatus::kOk;
  }
  hal::HalStatus disable() noexcept {
    enabled_ = false;
    return hal::HalStatus::kOk;
  }
  hal::HalStatus reset_fault() noexcept {
    return next_ >= samples_ ? hal::HalStatus::kTimeout : hal::HalStatus::kOk;
  }

  hal::HalStatus read(State& state) noexcept {
    ++counters_.reads;
    if (!configured_) {
      ++counters_.read_errors;
      return hal::HalStatus::kNotConfigured;
    }
    if (next_ >= samples_) {  // end of the recording: no new sample, the clock runs on
      now_us_ += period_us_;
      ++counters_.read_errors;
      ++counters_.lost_samples;
      return hal::HalStatus::kTimeout;
    }
    for (int i = 0; i < N; ++i) {
      state.q(i) = from_q16_raw<Scalar>(q_raw_[next_][i]);
      state.qd(i) = from_q16_raw<Scalar>(qd_raw_[next_][i]);
      state.status[i] = hal::kJointValid;
    }
    now_us_ = static_cast<std::uint64_t>(next_) * period_us_;
    state.timestamp_us = now_us_;
    state.sample_counter = static_cast<std::uint32_t>(next_) + 1u;
    ++next_;
    return hal::HalStatus::kOk;
  }

  // The command is the replay's output: kept for the digest (zero unless enabled).
  hal::HalStatus write(const Command& command) noexcept {
    ++counters_.writes;
    for (int i = 0; i < N; ++i) {
      const bool on = enabled_ && !stopped_ && (command.enable_mask & (1u << i)) != 0;
      applied_(i) = on ? command.torque(i) : Scalar(0);
    }
    return hal::HalStatus::kOk;
  }

  // The watchdog's path (an interrupt, while the loop may be anywhere in its cycle): the
  // output stage off and every torque zero, latched until reset; touches no loop state. On a
  // board this is the gate-driver enable pin and the PWM compare registers.
  void emergency_stop() noexcept {
    stopped_ = true;
    enabled_ = false;
    for (int i = 0; i < N; ++i) applied_(i) = Scalar(0);
  }
  bool stopped() const noexcept { return stopped_; }

  std::uint64_t now_us() const noexcept { return now_us_; }
  const hal::HalCounters& counters() const { return counters_; }
  const Vec<Scalar, N>& applied_torque() const { return applied_; }
  int samples() const { return samples_; }

 private:
  const std::int32_t (*q_raw_)[N];
  const std::int32_t (*qd_raw_)[N];
  int samples_;
  std::uint32_t period_us_;
  int next_ = 0;
  bool configured_ = false;
  volatile bool stopped_ = false;
  bool enabled_ = false;
  std::uint64_t now_us_ = 0;
  Vec<Scalar, N> applied_ = Vec<Scalar, N>::Zero();
  hal::HalCounters counters_{};
};

}  // namespace nldo::fw
