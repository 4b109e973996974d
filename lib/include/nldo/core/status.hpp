// Errors are values. Every step of the core returns one of these; a non-kNone result means
// the step changed no state, and the caller (firmware state machine) decides the reaction.
#pragma once

#include <cstdint>

namespace nldo {

enum class StepError : std::uint8_t {
  kNone = 0,
  kNonFiniteInput,       // NaN or Inf in q, qd, qdd or tau
  kPositionOutOfRange,   // q outside the configured workspace
  kVelocityOutOfRange,   // |qd| above the configured limit
  kTorqueOutOfRange,     // |tau| above the configured limit
  kSingularInertia,      // the inertia estimate was not positive definite at q
  kArithmeticSaturation, // a fixed-point operation saturated during the step
};

constexpr const char* to_string(StepError error) {
  switch (error) {
    case StepError::kNone: return "none";
    case StepError::kNonFiniteInput: return "non-finite input";
    case StepError::kPositionOutOfRange: return "position out of range";
    case StepError::kVelocityOutOfRange: return "velocity out of range";
    case StepError::kTorqueOutOfRange: return "torque out of range";
    case StepError::kSingularInertia: return "inertia estimate not positive definite";
    case StepError::kArithmeticSaturation: return "fixed-point saturation";
  }
  return "unknown";
}

}  // namespace nldo
