// verify_in_simulation: checks the options and runs the closed loop for the arm's size
// (verify_loop_impl.hpp says what is simulated and what the envelope is); verify_text.
#include <iomanip>
#include <sstream>

#include "design.hpp"
#include "verify_loop.hpp"

namespace nldo_design {

Result<VerifyResult> verify_in_simulation(const std::vector<std::unique_ptr<DynModel>>& models, const Robot& robot,
                                          const Spec& spec, const Bounds& b, const Design& d,
                                          const VerifyOptions& o) {
  if (models.empty()) return ToolError{"verify: no model"};
  if (o.substeps < 1) return ToolError{"verify: substeps must be >= 1"};
  const DynModel& plant = *models.front();  // the central parameters
  switch (robot.n) {
    case 1: return ToolError{"verify: a 1-joint arm is not supported (the core's Vec<1> and Mat<1> coincide)"};
    case 2: return verify_detail::closed_loop<2>(plant, robot, spec, b, d, o);
    case 3: return verify_detail::closed_loop<3>(plant, robot, spec, b, d, o);
    case 4: return verify_detail::closed_loop<4>(plant, robot, spec, b, d, o);
    case 5: return verify_detail::closed_loop<5>(plant, robot, spec, b, d, o);
    case 6: return verify_detail::closed_loop<6>(plant, robot, spec, b, d, o);
    case 7: return verify_detail::closed_loop<7>(plant, robot, spec, b, d, o);
    default: break;
  }
  return ToolError{"verify: 2..7 joints supported"};
}

std::string verify_text(const Spec& s, const Design& d, const VerifyResult& v) {
  std::ostringstream o;
  o << std::setprecision(5);
  o << "Verification in simulation (plant = model, RK4 at " << s.period_s << " s / substeps, CTC + NLDO at dt = "
    << s.period_s << " s, constant disturbance, " << v.duration_s << " s):\n";
  o << "  rates (1/s): required beta " << s.beta << ", designed " << d.rate_designed << ", certified "
    << v.rate_certified << ", sampled-data guarantee " << v.rate_sampled << "\n";
  o << "  measured: sqrt(W) decays at " << v.rate_measured << " /s (fit), worst " << v.rate_worst
    << " /s (t >= 0.05 s); ||e|| at " << v.error_rate_measured << " /s, over " << v.window_samples
    << " samples\n";
  o << "  ||e|| " << v.error0 << " -> " << v.error_final << " N.m; sqrt(W) " << v.sqrt_w0 << " -> "
    << v.sqrt_w_final << " (floor " << v.floor << ", max residual " << v.max_residual << ")\n";
  o << "  rates (1/s) side by side: continuous certified " << v.rate_certified << ", sampled (W bound) "
    << v.rate_sampled << ", sampled (discrete Lyapunov) " << v.rate_sampled_lmi << " | measured sqrt(W) "
    << v.rate_measured << ", ||e||_X " << v.rate_measured_p << "\n";
  if (v.p_envelope)
    o << "  envelope ||e_k||_X <= envp_k (rho = " << std::setprecision(9) << d.sl_rho << std::setprecision(5)
      << "): max excess " << v.envelope_excess_p << " of ||e0||_X (floor " << v.floor_p << ") -> "
      << (v.envelope_excess_p <= 0.0 ? "INSIDE" : "VIOLATED") << "\n";
  o << "  envelope sqrt(W_k) <= env_k: ";
  if (v.w_envelope)
    o << "max excess " << v.envelope_excess << " of sqrt(W0) -> " << (v.envelope_excess <= 0.0 ? "INSIDE" : "VIOLATED");
  else
    o << "not checked (the W bound's sampled rate is not positive)";
  o << "; boxes: max |qd|/qd_max " << v.max_velocity_ratio
    << ", workspace " << (v.in_workspace ? "kept" : "LEFT") << ", faults " << v.faults << "\n";
  return o.str();
}

}  // namespace nldo_design
