// The chain range certificate and the whole-step certificate in the design tool:
// nldo::analysis::certify_chain and certify_step run over the spec's boxes (docs/fixed-point.md
// describes the method).
#include <algorithm>
#include <cmath>

#include "chain_description.hpp"
#include "design.hpp"
#include "nldo/analysis/chain_certificate.hpp"
#include "nldo/analysis/step_certificate.hpp"
#include "nldo/model/scara.hpp"

namespace nldo_design {
namespace {

constexpr int kSplits = 3;  // 3^N sub-boxes, as the core's certificate tests

ChainRanges to_ranges(const nldo::analysis::ChainCertificate& c) {
  ChainRanges r;
  r.present = true;
  r.splits = kSplits;
  r.boxes = c.boxes;
  r.frac_bits = c.frac_bits;
  r.max_magnitude = c.max_magnitude;
  r.items = {{"cos/sin theta", c.trig},
             {"frame origins", c.origin},
             {"composite mass", c.composite_mass},
             {"composite first moment", c.composite_first_moment},
             {"composite inertia", c.composite_inertia},
             {"link force", c.link_force},
             {"link moment", c.link_moment},
             {"M^ (CRBA)", c.mass_matrix},
             {"N^ = C qd + G (RNEA)", c.nonlinear_effects}};
  r.mass_matrix_err_lsb = c.mass_matrix_err_lsb;
  r.nonlinear_effects_err_lsb = c.nonlinear_effects_err_lsb;
  return r;
}

template <int N>
ChainRanges certify(const Robot& robot, double margin, int max_frac_bits) {
  const nldo::model::ChainDescription<N> desc = chain_description<N>(robot);
  for (int f = max_frac_bits; f >= 1; --f) {
    const nldo::analysis::ChainCertificate c = nldo::analysis::certify_chain(desc, f, kSplits);
    if (margin * c.max_magnitude < std::ldexp(1.0, 31 - f)) return to_ranges(c);
  }
  ChainRanges none = to_ranges(nldo::analysis::certify_chain(desc, 1, kSplits));
  none.frac_bits = 0;
  return none;
}

template <int N, class MakeModel>
StepRanges certify_step_n(MakeModel make, const Robot& boxed, const Spec& s, const Bounds& b, const Design& d) {
  nldo::analysis::StepBox<N> box;
  for (int i = 0; i < N; ++i) {
    box.position_min(i) = s.q_min(i);
    box.position_max(i) = s.q_max(i);
    box.velocity_max(i) = s.qd_max(i);
    box.torque_max(i) = boxed.tau_max(i);
    box.disturbance_max(i) = s.disturbance_max(i);
    box.qdd_max(i) = s.qdd_max(i);
    box.e_max(i) = s.e_max(i);
    box.ed_max(i) = s.ed_max(i);
    box.kp(i) = s.kp(i);
    box.kd(i) = s.kd(i);
    for (int j = 0; j < N; ++j) box.y(i, j) = d.y(i, j);
  }
  box.period_s = s.period_s;
  // Three pieces per joint M^ depends on (one for the others: M^ does not see them, N^ only
  // through gravity), each box halved along its widest such joint until about kLeafBudget
  // boxes: interval LDL^T over a wide box loses the pivots (dependency), over these the
  // solve's bounds approach those of the linear map w -> M^-1 w (docs/fixed-point.md). A box
  // whose pivots are still not certified is halved further, up to 16 more times.
  constexpr long kLeafBudget = 20000;
  nldo::analysis::StepSplits<N> splits = nldo::analysis::StepSplits<N>::uniform(1, 1, 0);
  long base = 1;
  for (int a : b.active) {
    splits.position[a] = 3;
    base *= 3;
  }
  for (int i = 0; i < N; ++i) splits.bisect[i] = splits.position[i] > 1;
  while (base << (splits.min_bisections + 1) <= kLeafBudget) ++splits.min_bisections;
  splits.bisections = std::min(nldo::analysis::kMaxStepBisections, splits.min_bisections + 16);
  const nldo::analysis::StepCertificate c =
      nldo::analysis::choose_step_frac_bits<N>(make, box, s.fixed_point_margin, splits);
  StepRanges r;
  r.present = true;
  r.boxes = c.boxes;
  r.leaves = c.leaves;
  r.unfactored = c.unfactored_boxes;
  r.bisections = splits.bisections;
  r.min_bisections = splits.min_bisections;
  r.frac_bits = c.frac_bits;
  r.max_magnitude = c.max_magnitude;
  for (int q = 0; q < nldo::analysis::kStepQuantities; ++q)
    r.items.push_back({nldo::analysis::step_quantity_name(q), c.bound[q]});
  return r;
}

template <int N>
StepRanges certify_chain_step(const Robot& boxed, const Spec& s, const Bounds& b, const Design& d) {
  const nldo::model::ChainDescription<N> desc = chain_description<N>(boxed);
  auto make = [&desc] { return nldo::model::SerialChain<N, nldo::analysis::QErrorBound>(desc); };
  return certify_step_n<N>(make, boxed, s, b, d);
}

}  // namespace

StepRanges certify_step_ranges(const Robot& robot, const Spec& spec, const Bounds& b, const Design& d) {
  Robot boxed = robot;
  boxed.q_min = spec.q_min;
  boxed.q_max = spec.q_max;
  boxed.qd_max = spec.qd_max;
  if (robot.kind == RobotKind::kScara) {
    // The closed-form model with its closed-form solver, as the SCARA firmware runs them.
    nldo::model::ScaraPhysical p;
    const std::vector<double>& v = robot.scara;
    p.m1 = v[0]; p.m2 = v[1]; p.m3 = v[2]; p.m4 = v[3];
    p.I1 = v[4]; p.I2 = v[5]; p.I3 = v[6]; p.I4 = v[7];
    p.a1 = v[8]; p.a2 = v[9]; p.x1 = v[10]; p.x2 = v[11]; p.g = v[12];
    const nldo::model::ScaraLumped lumped = nldo::model::lumped(p);
    auto make = [&lumped] { return nldo::model::Scara<nldo::analysis::QErrorBound>(lumped); };
    return certify_step_n<4>(make, boxed, spec, b, d);
  }
  if (robot.kind != RobotKind::kChain) return StepRanges{};
  switch (robot.n) {
    case 1: return certify_chain_step<1>(boxed, spec, b, d);
    case 2: return certify_chain_step<2>(boxed, spec, b, d);
    case 3: return certify_chain_step<3>(boxed, spec, b, d);
    case 4: return certify_chain_step<4>(boxed, spec, b, d);
    case 5: return certify_chain_step<5>(boxed, spec, b, d);
    case 6: return certify_chain_step<6>(boxed, spec, b, d);
    default: return certify_chain_step<7>(boxed, spec, b, d);
  }
}

ChainRanges certify_chain_ranges(const Robot& robot, const Spec& spec, int max_frac_bits) {
  if (robot.kind != RobotKind::kChain) return ChainRanges{};
  Robot boxed = robot;  // the certificate's box: the spec's workspace and velocity limits
  boxed.q_min = spec.q_min;
  boxed.q_max = spec.q_max;
  boxed.qd_max = spec.qd_max;
  const double m = spec.fixed_point_margin;
  switch (robot.n) {
    case 1: return certify<1>(boxed, m, max_frac_bits);
    case 2: return certify<2>(boxed, m, max_frac_bits);
    case 3: return certify<3>(boxed, m, max_frac_bits);
    case 4: return certify<4>(boxed, m, max_frac_bits);
    case 5: return certify<5>(boxed, m, max_frac_bits);
    case 6: return certify<6>(boxed, m, max_frac_bits);
    default: return certify<7>(boxed, m, max_frac_bits);  // parse_robot allows 1..7 links
  }
}

}  // namespace nldo_design
