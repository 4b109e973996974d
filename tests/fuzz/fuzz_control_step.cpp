// The control step itself (docs/robustness.md): JointController on the SCARA of section 5
// (the proposed NLDO sharing the CTC's model), in double, float and Q<16>, fed up to 64
// consecutive steps of arbitrary measurements and references: finite values from tiny to
// 1e308, NaN, +-Inf. The observer state carries over between the steps of one input.
// Properties of every step:
//  1. the torque command is finite and within the configured limit of every joint;
//  2. an error gives zero torque on every joint and is counted (faulted_steps), and every
//     step is counted (steps);
//  3. a non-finite measurement or reference (float, double) is an error, never a torque;
//  4. Q<16>: any saturation, division by zero or domain error inside the step is the error
//     kArithmeticSaturation (or an earlier input error), never a silently clipped torque.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "nldo/control/joint_controller.hpp"
#include "nldo/fixed/q.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/observer/special_cases.hpp"

#include "fuzz_reader.hpp"

namespace {

[[noreturn]] void violated(const char* scalar, const char* what, int joint, double v) {
  std::fprintf(stderr, "fuzz_control_step: %s: property violated: %s (joint %d, %.17g)\n", scalar,
               what, joint, v);
  std::fflush(stderr);
  __builtin_trap();
}

using nldo::fuzz::Reader;

constexpr double kTorqueLimit = 20.0;  // N.m (N on the quill), every joint

template <class Scalar>
void run(Reader& in, const char* name) {
  using Model = nldo::model::Scara<Scalar>;
  using Ctl = nldo::control::JointController<Model>;
  static const Model scara;
  Ctl ctl(scara);
  typename Ctl::Config cc;
  cc.gains.kp = Ctl::Vector::Constant(Scalar(2.0));
  cc.gains.kv = Ctl::Vector::Constant(Scalar(1.5));
  cc.torque_limit = Ctl::Vector::Constant(Scalar(kTorqueLimit));
  cc.observer.y = nldo::observer::scalar_gain<4>(95.8);
  cc.observer.period_s = 1e-3;
  if (ctl.configure(cc) != nldo::observer::ConfigError::kNone) violated(name, "configure", -1, 0);
  for (int k = 0; k < 64 && !in.empty(); ++k) {
    typename Ctl::Vector q, qd;
    nldo::control::Reference<Scalar, 4> ref;
    bool finite = true;
    auto take = [&](Scalar& out) {
      const double v = in.value();
      finite = finite && std::isfinite(static_cast<double>(static_cast<Scalar>(v)));
      out = static_cast<Scalar>(v);
    };
    for (int j = 0; j < 4; ++j) {
      take(q(j));
      take(qd(j));
      take(ref.q(j));
      take(ref.qd(j));
      take(ref.qdd(j));
    }
    const nldo::control::ControllerCounters before = ctl.counters();
    const std::uint32_t events = nldo::ArithmeticEvents<Scalar>::count();
    const auto out = ctl.step(q, qd, ref);
    const bool evented = nldo::ArithmeticEvents<Scalar>::count() != events;
    for (int j = 0; j < 4; ++j) {
      const double t = static_cast<double>(out.torque_command(j));
      if (!std::isfinite(t)) violated(name, "non-finite torque", j, t);
      if (std::fabs(t) > kTorqueLimit) violated(name, "torque above the limit", j, t);
      if (out.error != nldo::StepError::kNone && t != 0.0)
        violated(name, "torque with an error", j, t);
    }
    const nldo::control::ControllerCounters& after = ctl.counters();
    if (after.steps != before.steps + 1) violated(name, "steps not counted", -1, after.steps);
    if (after.faulted_steps !=
        before.faulted_steps + (out.error != nldo::StepError::kNone ? 1u : 0u))
      violated(name, "faulted step not counted", -1, after.faulted_steps);
    if (!finite && out.error == nldo::StepError::kNone)
      violated(name, "non-finite input gave a torque", -1, 0);
    if (evented && out.error == nldo::StepError::kNone)
      violated(name, "arithmetic event without an error", -1, 0);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  Reader in{data + 1, size - 1};
  nldo::fixed::reset_counters();
  switch (data[0] % 3) {
    case 0: run<double>(in, "double"); break;
    case 1: run<float>(in, "float"); break;
    default: run<nldo::fixed::Q<16>>(in, "Q<16>"); break;
  }
  return 0;
}
