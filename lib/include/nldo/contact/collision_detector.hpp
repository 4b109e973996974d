// Collision detector on an external-torque estimate (contact/external_torque.hpp), in the
// style of industrial arms' collision behaviour: two levels per joint (contact: "something
// touches", collision: "stop"), each with a Cartesian force level on the estimated wrench.
//
// Threshold of joint i at level l, per sample:
//     th_l,i = static_l,i + velocity_gain_l,i |qd_i| + model_gain_l,i |tau_applied,i|,
// a floor (sensor noise, quantisation, the observer's residual), a friction-like part that
// grows with speed, and a model-uncertainty part: a relative model error e leaves an estimate
// error of at most about e |tau| (docs/contact.md). A channel (one joint, or the Cartesian
// |f|, at one level) goes active after debounce_samples consecutive samples with
// value > threshold and releases after release_samples consecutive samples with
// value < release_ratio * threshold (hysteresis); between the two it keeps its state.
//
// Isolation: forces on link k produce torque only at joints 0..k, so the most distal joint
// whose estimate exceeds its contact threshold at this sample is the link index reported
// (-1: none). Every onset and release is an event value (sample, level, joint or Cartesian,
// estimator, value, threshold, isolated link); the step carries the sample's wrench estimate
// if one was given.
//
// The Cartesian value is |f| of the wrench's first three rows, computed as s sqrt(sum u_i^2)
// with u_i = f_i / s, s the power of two at or above the collision force level (so the scaling
// is exact in fixed point), and |u_i| clipped at 16: fixed point cannot overflow, and a value
// above 16 s is reported as at least 16 s (far above both levels).
//
// Header-only, allocation-free, no exceptions; Scalar double, float or Q<F>; the same inputs
// give bit-identical outputs (no state but the counters and channel states).
#pragma once

#include <cstdint>

#include "nldo/core/error.hpp"
#include "nldo/core/input_bounds.hpp"
#include "nldo/core/scalar.hpp"
#include "nldo/core/status.hpp"
#include "nldo/core/types.hpp"

namespace nldo::contact {

enum class ContactLevel : std::uint8_t { kContact = 0, kCollision = 1, kCount };
enum class EventSource : std::uint8_t { kJoint, kCartesian };
enum class EventKind : std::uint8_t { kOnset, kRelease };
enum class EstimatorId : std::uint8_t { kNldo, kMomentumObserver, kOther };

constexpr const char* to_string(ContactLevel l) {
  return l == ContactLevel::kContact ? "contact"
                                     : (l == ContactLevel::kCollision ? "collision" : "unknown");
}
constexpr const char* to_string(EstimatorId e) {
  switch (e) {
    case EstimatorId::kNldo: return "nldo";
    case EstimatorId::kMomentumObserver: return "momentum";
    case EstimatorId::kOther: return "other";
  }
  return "unknown";
}

template <int N>
struct LevelThresholds {
  Vec<double, N> static_part = Vec<double, N>::Constant(1.0);  // N.m or N, > 0
  Vec<double, N> velocity_gain = Vec<double, N>::Zero();       // N.m.s/rad (N.s/m), >= 0
  Vec<double, N> model_gain = Vec<double, N>::Zero();          // fraction of |tau|, >= 0
  double force = 0.0;                                          // Cartesian |f| level, N; 0 = off
};

template <int N>
struct DetectorConfig {
  LevelThresholds<N> level[2];  // [kContact], [kCollision]; collision >= contact entrywise
  int debounce_samples = 3;     // >= 1
  int release_samples = 10;     // >= 1
  double release_ratio = 0.7;   // in (0, 1]
  EstimatorId estimator = EstimatorId::kNldo;
};

enum class DetectorConfigError : std::uint8_t {
  kNone = 0,
  kBadThreshold,      // a threshold part non-finite, negative, or a static part not > 0
  kLevelsNotOrdered,  // a collision part below the contact part
  kBadDebounce,       // debounce_samples or release_samples < 1
  kBadReleaseRatio,   // release_ratio not in (0, 1]
  kCount,
};

template <class Scalar>
struct ContactEvent {
  std::uint32_t sample = 0;
  EventKind kind = EventKind::kOnset;
  ContactLevel level = ContactLevel::kContact;
  EventSource source = EventSource::kJoint;
  EstimatorId estimator = EstimatorId::kNldo;
  std::int8_t joint = -1;          // the joint of a joint channel, -1 for Cartesian
  std::int8_t isolated_link = -1;  // most distal joint above its contact threshold, -1: none
  Scalar value{};  // |tau_ext,i| or |f|
  Scalar threshold{};
};

template <class Scalar, int N>
struct DetectorStep {
  static constexpr int kMaxEvents = 2 * (N + 1);
  ContactEvent<Scalar> events[kMaxEvents];
  int event_count = 0;
  bool contact = false;    // any channel active at the contact level after this step
  bool collision = false;  // any channel active at the collision level
  std::int8_t isolated_link = -1;
  StepError error = StepError::kNone;
  // The wrench estimate of this sample, if step() was given one: one copy for all the step's
  // events (they share the sample), which keeps the step small on the stack of a joint
  // controller.
  bool has_wrench = false;
  Vec<Scalar, 6> wrench = Vec<Scalar, 6>::Zero();
};

struct DetectorCounters {
  std::uint32_t steps = 0;
  std::uint32_t rejected_inputs = 0;
  std::uint32_t saturated_steps = 0;
  std::uint32_t onsets[2] = {0, 0};
  std::uint32_t releases[2] = {0, 0};
};

template <class Scalar, int N>
class CollisionDetector {
  static_assert(N >= 1 && N <= 127, "joint indices are reported as int8_t");

 public:
  using Vector = Vec<Scalar, N>;
  using Wrench = Vec<Scalar, 6>;
  using Step = DetectorStep<Scalar, N>;
  static constexpr int kChannels = N + 1;  // joints, then the Cartesian force

  Error<DetectorConfigError> configure(const DetectorConfig<N>& c) {
    using E = Error<DetectorConfigError>;
    const char* names[2] = {"level[contact]", "level[collision]"};
    for (int l = 0; l < 2; ++l) {
      const LevelThresholds<N>& t = c.level[l];
      for (int i = 0; i < N; ++i) {
        const double parts[3] = {t.static_part(i), t.velocity_gain(i), t.model_gain(i)};
        const char* part_names[3] = {".static_part[", ".velocity_gain[", ".model_gain["};
        for (int k = 0; k < 3; ++k) {
          const bool ok = is_finite(parts[k]) && (k == 0 ? parts[k] > 0.0 : parts[k] >= 0.0);
          if (!ok) {
            E e = E::make(DetectorConfigError::kBadThreshold, names[l]);
            e.detail.append(part_names[k])
                .append_int(i)
                .append(k == 0 ? "]: must be > 0" : "]: must be >= 0");
            return e;
          }
        }
      }
      if (!is_finite(t.force) || t.force < 0.0) {
        E e = E::make(DetectorConfigError::kBadThreshold, names[l]);
        e.detail.append(".force: must be finite and >= 0");
        return e;
      }
    }
    const LevelThresholds<N>&lo = c.level[0], &hi = c.level[1];
    for (int i = 0; i < N; ++i) {
      if (hi.static_part(i) < lo.static_part(i) || hi.velocity_gain(i) < lo.velocity_gain(i) ||
          hi.model_gain(i) < lo.model_gain(i)) {
        E e = E::make(DetectorConfigError::kLevelsNotOrdered, "joint ");
        e.detail.append_int(i).append(": collision threshold part below the contact one");
        return e;
      }
    }
    if ((lo.force > 0.0) != (hi.force > 0.0) || hi.force < lo.force)
      return E::make(DetectorConfigError::kLevelsNotOrdered,
                     "force: both levels on with collision >= contact, or both off");
    if (c.debounce_samples < 1 || c.release_samples < 1)
      return E::make(DetectorConfigError::kBadDebounce,
                     "debounce_samples and release_samples must be >= 1");
    if (!(c.release_ratio > 0.0 && c.release_ratio <= 1.0))
      return E::make(DetectorConfigError::kBadReleaseRatio, "release_ratio must be in (0, 1]");
    for (int l = 0; l < 2; ++l) {
      for (int i = 0; i < N; ++i) {
        static_(l, i) = from_double<Scalar>(c.level[l].static_part(i));
        velocity_gain_(l, i) = from_double<Scalar>(c.level[l].velocity_gain(i));
        model_gain_(l, i) = from_double<Scalar>(c.level[l].model_gain(i));
      }
      force_[l] = from_double<Scalar>(c.level[l].force);
    }
    force_on_ = hi.force > 0.0;
    double scale = 1.0;  // a power of two >= the collision force (>= 1/256 N)
    while (force_on_ && scale < hi.force) scale *= 2.0;
    while (force_on_ && scale * 0.5 >= hi.force && scale > 1.0 / 256.0) scale *= 0.5;
    force_scale_ = from_double<Scalar>(scale);
    inv_force_scale_ = from_double<Scalar>(1.0 / scale);
    debounce_ = c.debounce_samples;
    release_ = c.release_samples;
    release_ratio_ = from_double<Scalar>(c.release_ratio);
    estimator_ = c.estimator;
    reset();
    return E::success();
  }

  // All channels inactive, counts cleared (the counters are kept).
  void reset() {
    for (int l = 0; l < 2; ++l)
      for (int c = 0; c < kChannels; ++c) channels_[l][c] = Channel{};
  }

  // One sample. wrench (optional) is the wrench estimate [f; n] at this sample: it feeds the
  // Cartesian channels and is copied into the step. On an error no state changes.
  Step step(std::uint32_t sample, const Vector& tau_ext, const Vector& qd,
            const Vector& tau_applied, const Wrench* wrench = nullptr) {
    using std::abs;
    using std::sqrt;
    Step out;
    ++counters_.steps;
    if (!all_finite(tau_ext) || !all_finite(qd) || !all_finite(tau_applied) ||
        (wrench != nullptr && !all_finite(*wrench))) {
      ++counters_.rejected_inputs;
      out.error = StepError::kNonFiniteInput;
      return out;
    }
    if (wrench != nullptr) {
      out.has_wrench = true;
      out.wrench = *wrench;
    }
    const std::uint32_t events_before = ArithmeticEvents<Scalar>::count();
    Scalar value[kChannels]{};
    Scalar threshold[2][kChannels]{};
    for (int i = 0; i < N; ++i) {
      value[i] = abs(tau_ext(i));
      const Scalar v = abs(qd(i)), t = abs(tau_applied(i));
      for (int l = 0; l < 2; ++l)
        threshold[l][i] = static_(l, i) + velocity_gain_(l, i) * v + model_gain_(l, i) * t;
    }
    const bool cartesian = force_on_ && wrench != nullptr;
    if (cartesian) {
      const Scalar limit(16);
      Scalar sum(0);
      for (int k = 0; k < 3; ++k) {
        Scalar u = (*wrench)(k)*inv_force_scale_;
        if (u > limit) u = limit;
        if (u < -limit) u = -limit;
        sum = sum + u * u;
      }
      value[N] = force_scale_ * sqrt(sum);
      threshold[0][N] = force_[0];
      threshold[1][N] = force_[1];
    }
    std::int8_t link = -1;
    for (int i = N - 1; i >= 0; --i)
      if (value[i] > threshold[0][i]) {
        link = static_cast<std::int8_t>(i);
        break;
      }
    // Release thresholds, then the saturation check before any state changes.
    Scalar release[2][kChannels]{};
    const int channels = cartesian ? kChannels : N;
    for (int l = 0; l < 2; ++l)
      for (int c = 0; c < channels; ++c) release[l][c] = release_ratio_ * threshold[l][c];
    if (ArithmeticEvents<Scalar>::count() != events_before) {
      ++counters_.saturated_steps;
      out.error = StepError::kArithmeticSaturation;
      return out;
    }
    out.isolated_link = link;
    for (int l = 0; l < 2; ++l) {
      for (int c = 0; c < channels; ++c) {
        Channel& ch = channels_[l][c];
        bool fire = false;
        if (!ch.active) {
          ch.count = value[c] > threshold[l][c] ? ch.count + 1 : 0;
          if (ch.count >= debounce_) {
            ch.active = true;
            ch.count = 0;
            fire = true;
            ++counters_.onsets[l];
          }
        } else {
          ch.count = value[c] < release[l][c] ? ch.count + 1 : 0;
          if (ch.count >= release_) {
            ch.active = false;
            ch.count = 0;
            fire = true;
            ++counters_.releases[l];
          }
        }
        if (fire) {
          ContactEvent<Scalar>& e = out.events[out.event_count++];
          e.sample = sample;
          e.kind = ch.active ? EventKind::kOnset : EventKind::kRelease;
          e.level = static_cast<ContactLevel>(l);
          e.source = c < N ? EventSource::kJoint : EventSource::kCartesian;
          e.estimator = estimator_;
          e.joint = c < N ? static_cast<std::int8_t>(c) : std::int8_t{-1};
          e.isolated_link = link;
          e.value = value[c];
          e.threshold = threshold[l][c];
        }
      }
    }
    for (int c = 0; c < kChannels; ++c) {
      out.contact = out.contact || channels_[0][c].active;
      out.collision = out.collision || channels_[1][c].active;
    }
    return out;
  }

  bool active(ContactLevel level, int channel) const {
    return channels_[static_cast<int>(level)][channel].active;
  }
  const DetectorCounters& counters() const { return counters_; }

 private:
  struct Channel {
    bool active = false;
    int count = 0;  // consecutive samples above (inactive) or below release (active)
  };

  Mat<Scalar, 2, N> static_ = Mat<Scalar, 2, N>::Zero();
  Mat<Scalar, 2, N> velocity_gain_ = Mat<Scalar, 2, N>::Zero();
  Mat<Scalar, 2, N> model_gain_ = Mat<Scalar, 2, N>::Zero();
  Scalar force_[2]{};
  Scalar force_scale_{}, inv_force_scale_{};
  bool force_on_ = false;
  int debounce_ = 3, release_ = 10;
  Scalar release_ratio_{};
  EstimatorId estimator_ = EstimatorId::kNldo;
  Channel channels_[2][kChannels]{};
  DetectorCounters counters_{};
};

}  // namespace nldo::contact
