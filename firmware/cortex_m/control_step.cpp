// The 1 kHz path of the firmware: one ControlLoop cycle, and the JointController step alone
// (for the report's per-step count). Its own flags: NLDO_FW_HOT_PATH_FLAGS (CMakeLists.txt,
// app_config.hpp). Nothing here is firmware-specific: it is the host's control step.
#include "app_config.hpp"

namespace nldo::fw::app {

nldo::fw::CycleResult<Scalar, kDof> cycle(const Reference& ref) { return g_loop.cycle(ref); }

nldo::control::StepOutput<Scalar, kDof> step(const Vector& q, const Vector& qd, const Reference& ref) {
  return g_controller.step(q, qd, ref);
}

}  // namespace nldo::fw::app
