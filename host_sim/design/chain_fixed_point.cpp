// The chain range certificate in the design tool: nldo::analysis::certify_chain run over the
// spec's workspace and velocity boxes (docs/fixed-point.md describes the method).
#include <cmath>

#include "chain_description.hpp"
#include "design.hpp"
#include "nldo/analysis/chain_certificate.hpp"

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

}  // namespace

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
