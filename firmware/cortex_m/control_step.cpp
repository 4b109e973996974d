// The 1 kHz path of the firmware: one ControlLoop cycle, and the JointController step and the
// collision detector step alone (for the report's per-step counts). Its own flags: NLDO_FW_HOT_PATH_FLAGS (CMakeLists.txt,
// app_config.hpp). Nothing here is firmware-specific: it is the host's control step.
#include "app_config.hpp"

namespace nldo::fw::app {

nldo::fw::CycleResult<Scalar, kDof> cycle(const Reference& ref) { return g_loop.cycle(ref); }

nldo::control::StepOutput<Scalar, kDof> step(const Vector& q, const Vector& qd, const Reference& ref) {
  return g_controller.step(q, qd, ref);
}

nldo::contact::DetectorStep<Scalar, kDof> detect(std::uint32_t sample, const Vector& tau_hat, const Vector& qd,
                                                 const Vector& torque) {
  return g_detector.step(sample, tau_hat, qd, torque);
}

}  // namespace nldo::fw::app
