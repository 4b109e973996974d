// nldo_design: the chain range certificate and the whole-step certificate in the fixed-point
// analysis, and the discrete-time (sampled) Lyapunov rate with the design objective that
// maximises it. Tolerances are argued at each check.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <type_traits>
#include <utility>

#include "chain_description.hpp"
#include "design.hpp"
#include "linalg.hpp"
#include "nldo/analysis/chain_certificate.hpp"
#include "nldo/analysis/step_certificate.hpp"
#include "nldo/control/computed_torque.hpp"
#include "nldo/core/ldlt.hpp"
#include "nldo/fixed.hpp"
#include "nldo/model/scara.hpp"
#include "nldo/model/serial_chain.hpp"

using namespace nldo_design;

namespace {

const std::string kRobots = NLDO_DESIGN_ROBOTS;
const std::string kSpecs = NLDO_DESIGN_SPECS;
const std::string kHere = NLDO_DESIGN_TEST_DIR;

struct Case {
  Robot robot;
  Spec spec;
  std::vector<std::unique_ptr<DynModel>> models;
  Bounds b;
  Design d;
};

std::string read(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Case design(const std::string& robot, const std::string& spec, const std::string& spec_patch = "") {
  Case c;
  c.robot = load_robot(kRobots + "/" + robot).value();
  std::string text = read(kSpecs + "/" + spec);
  if (!spec_patch.empty()) text = text.substr(0, text.rfind('}')) + ", " + spec_patch + "}";
  c.spec = parse_spec(text, spec, c.robot).value();
  c.models = make_models(c.robot, c.spec.parameter_box);
  c.b = compute_bounds(c.models, c.spec.q_min, c.spec.q_max, c.spec.qd_max, c.spec.grid_points)
            .value();
  c.d = design_observer(c.models, c.robot, c.spec, c.b).value();
  sampled_data_check(c.models, c.spec, c.b, c.d);
  return c;
}

int run_tool(const std::vector<std::string>& args, std::string& out, std::string& err) {
  std::vector<const char*> argv = {"nldo_design"};
  for (const std::string& a : args) argv.push_back(a.c_str());
  return run(static_cast<int>(argv.size()), argv.data(), out, err);
}

// --- chain range certificate -------------------------------------------------------------------

// The R-P-R arm as the core's ChainDescription, boxed by the spec (what the tool certifies).
nldo::model::ChainDescription<3> rpr_description(const Case& c) {
  nldo::model::ChainDescription<3> d{};
  d.gravity = nldo::model::Vector3d{c.robot.gravity[0], c.robot.gravity[1], c.robot.gravity[2]};
  for (int i = 0; i < 3; ++i) {
    const ChainLinkJson& l = c.robot.links[static_cast<size_t>(i)];
    d.links[i] = nldo::model::LinkDescription{
        l.alpha,
        l.a,
        l.theta,
        l.d,
        l.prismatic ? nldo::JointType::kPrismatic : nldo::JointType::kRevolute,
        l.axis_sign,
        l.mass,
        {l.com[0], l.com[1], l.com[2]},
        {l.inertia[0], l.inertia[1], l.inertia[2], l.inertia[3], l.inertia[4], l.inertia[5]},
        c.spec.q_min(i),
        c.spec.q_max(i),
        c.spec.qd_max(i),
        l.armature};
  }
  return d;
}

TEST(DesignChainCertificate, RprListsEveryIntermediateAndUsesTheCertifiedFormat) {
  const Case c = design("rpr_arm.json", "rpr_arm_beta3.json");
  const FixedPoint f = fixed_point_analysis(c.robot, c.spec, c.b, c.d).value();
  ASSERT_TRUE(f.chain.present);
  ASSERT_EQ(f.chain.items.size(), 9u);
  // The format is the step certificate's; the chain's listing is at that format or coarser.
  ASSERT_TRUE(f.step.present);
  EXPECT_LE(f.chain.frac_bits, f.step.frac_bits);
  EXPECT_EQ(f.frac_bits, f.chain.frac_bits);
  // The same certificate computed here from the core: the tool reports exactly its numbers.
  const auto desc = rpr_description(c);
  const nldo::analysis::ChainCertificate cert =
      nldo::analysis::certify_chain(desc, f.chain.frac_bits, 3);
  EXPECT_EQ(f.chain.max_magnitude, cert.max_magnitude);
  EXPECT_EQ(f.chain.items[5].bound, cert.link_force);
  EXPECT_EQ(f.chain.items[7].bound, cert.mass_matrix);
  EXPECT_EQ(f.chain.items[8].bound, cert.nonlinear_effects);
  EXPECT_EQ(f.chain.mass_matrix_err_lsb, cert.mass_matrix_err_lsb);
  // The chosen F holds margin x every value formed; the next finer one does not, unless the
  // step certificate is what stops it.
  EXPECT_LT(c.spec.fixed_point_margin * cert.max_magnitude,
            std::ldexp(1.0, 31 - f.chain.frac_bits));
  if (f.chain.frac_bits < f.step.frac_bits) {
    const double finer =
        nldo::analysis::certify_chain(desc, f.chain.frac_bits + 1, 3).max_magnitude;
    EXPECT_GE(c.spec.fixed_point_margin * finer, std::ldexp(1.0, 30 - f.chain.frac_bits));
  }
  // Exact values the boxes contain bound the certified ones from below: |cos| reaches 1 (joint 1
  // passes 0), the composite mass of link 1 is the arm's mass, |N^_i| at rest is the gravity
  // torque at the box's middle.
  EXPECT_EQ(f.chain.items[0].bound, 1.0);
  EXPECT_GE(f.chain.items[2].bound,
            c.robot.links[0].mass + c.robot.links[1].mass + c.robot.links[2].mass);
  VectorXd g;
  c.models[0]->nonlinear(0.5 * (c.spec.q_min + c.spec.q_max), VectorXd::Zero(3), g);
  EXPECT_GE(f.chain.items[8].bound, g.cwiseAbs().maxCoeff());

  // Through the tool: the JSON lists the items with their LSB and relative precision, the
  // header carries the certified format.
  const std::string dir = ::testing::TempDir();
  std::string out, err;
  ASSERT_EQ(
      run_tool({"--robot", kRobots + "/rpr_arm.json", "--spec", kSpecs + "/rpr_arm_beta3.json",
                "--json", dir + "/rpr.json", "--header", dir + "/rpr.hpp"},
               out, err),
      0)
      << err;
  EXPECT_NE(out.find("chain range certificate"), std::string::npos);
  EXPECT_NE(out.find("composite first moment"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(read(dir + "/rpr.json"));
  const nlohmann::json& cc = j.at("fixed_point").at("chain_certificate");
  EXPECT_EQ(cc.at("frac_bits").get<int>(), f.chain.frac_bits);
  EXPECT_EQ(cc.at("items").size(), 9u);
  const double lsb = std::ldexp(1.0, -f.frac_bits);
  for (const auto& it : cc.at("items")) {
    EXPECT_EQ(it.at("lsb").get<double>(), lsb);
    EXPECT_DOUBLE_EQ(it.at("relative_lsb").get<double>(), lsb / it.at("bound").get<double>());
  }
  EXPECT_EQ(cc.at("mass_matrix_error_lsb").get<double>(), f.chain.mass_matrix_err_lsb);
  const nlohmann::json& sc = j.at("fixed_point").at("step_certificate");
  EXPECT_EQ(sc.at("frac_bits").get<int>(), f.step.frac_bits);
  ASSERT_EQ(sc.at("items").size(), static_cast<size_t>(nldo::analysis::kStepQuantities));
  for (int q = 0; q < nldo::analysis::kStepQuantities; ++q) {
    const nlohmann::json& it = sc.at("items")[static_cast<size_t>(q)];
    EXPECT_EQ(it.at("quantity").get<std::string>(), nldo::analysis::step_quantity_name(q));
    EXPECT_EQ(it.at("bound").get<double>(), f.step.items[static_cast<size_t>(q)].bound);
    EXPECT_EQ(it.at("lsb").get<double>(), lsb);
  }
  EXPECT_NE(out.find("step certificate"), std::string::npos);
  EXPECT_NE(out.find("back substitution M^-1 w"), std::string::npos);
  EXPECT_EQ(j.at("fixed_point").at("frac_bits").get<int>(), f.frac_bits);
  EXPECT_NE(read(dir + "/rpr.hpp").find("kFracBits = " + std::to_string(f.frac_bits) + ";"),
            std::string::npos);
  std::printf("R-P-R: norm bounds Q<%d>, step Q<%d>, chain max %.4g, M^ err %.3g LSB, N^ err %.3g LSB\n",
              f.observer_frac_bits, f.step.frac_bits, f.chain.max_magnitude,
              f.chain.mass_matrix_err_lsb, f.chain.nonlinear_effects_err_lsb);
}

// The fixture's second link has xx = yy = 1e9 kg m^2 and zz = 0.01 on vertical joint axes: M^
// and N^ see only zz (and the masses of 1 kg), so the observer / CTC ranges fit int32, but the
// CRBA composite inertia carries xx = 1e9 exactly (xx = yy: the same about any vertical-axis
// rotation), beyond 2^30 / margin 2 = 5.4e8 even at Q<1>.
TEST(DesignChainCertificate, ARobotWhoseRangesExceedInt32IsRefusedNamingTheQuantity) {
  std::string out, err;
  const int code = run_tool({"--robot", kHere + "/fixtures/heavy_link.json", "--spec",
                             kHere + "/fixtures/heavy_link_spec.json"},
                            out, err);
  EXPECT_EQ(code, 5) << err;
  EXPECT_NE(err.find("cannot be met in int32"), std::string::npos) << err;
  EXPECT_NE(err.find("composite inertia <= "), std::string::npos) << err;
  EXPECT_EQ(err.find("M^ (CRBA)"), std::string::npos) << err;
  EXPECT_EQ(err.find("link force"), std::string::npos) << err;
  EXPECT_EQ(err.find("observer / CTC ranges need"), std::string::npos) << err;  // not that refusal
}

// --- the whole-step certificate -----------------------------------------------------------------

namespace sq = nldo::analysis;

// Largest |value| of each named intermediate of the step (sq::StepQuantity) as the firmware
// forms it in Q<F> (JointController::step, DisturbanceObserver::update with diagonal Y), over a
// seeded sample of the boxes the certificate covers. Each coordinate is at either end of its
// interval with probability 1/4 each (linear quantities peak at vertices), else uniform.
struct Reached {
  double v[sq::kStepQuantities] = {};
  std::uint32_t events = 0;  // Q saturations / divisions by zero over the run
  long samples = 0, solve_mismatches = 0;
};

template <int F, class Model>
Reached seeded_run(const Model& model, const Robot& r, const Spec& s, const Design& d, long samples,
                   std::uint64_t seed) {
  using Qf = nldo::fixed::Q<F>;
  constexpr int N = Model::kDof;
  using V = nldo::Vec<Qf, N>;
  using Solver = nldo::inertia_solver_t<Model>;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // A Q value inside [lo, hi] (the boxes hold the Q samples, as the step's input checks do:
  // an end rounded outwards is moved in by one LSB).
  auto draw = [&](double lo, double hi) {
    const double u = unit(rng);
    Qf v(u < 0.25 ? lo : u < 0.5 ? hi : lo + (hi - lo) * unit(rng));
    if (static_cast<double>(v) > hi) v = Qf::from_raw(v.raw() - 1);
    if (static_cast<double>(v) < lo) v = Qf::from_raw(v.raw() + 1);
    return v;
  };
  Reached out;
  auto raise = [&out](int q, Qf v) { out.v[q] = std::max(out.v[q], std::fabs(static_cast<double>(v))); };
  auto raise_all = [&raise](int q, const V& v) {
    for (int i = 0; i < N; ++i) raise(q, v(i));
  };
  V y, dt_y;
  nldo::control::ComputedTorqueGains<Qf, N> gains;
  for (int i = 0; i < N; ++i) {
    y(i) = Qf(d.y(i, i));
    dt_y(i) = Qf(s.period_s * d.y(i, i));
    gains.kp(i) = Qf(s.kp(i));
    gains.kv(i) = Qf(s.kd(i));
  }
  typename Model::Data data;
  nldo::model::DynamicsTerms<Qf, N> terms;
  const std::uint32_t events_before = nldo::ArithmeticEvents<Qf>::count();
  for (long k = 0; k < samples; ++k) {
    V q, qd, tau, tau_d;
    nldo::control::Reference<Qf, N> ref;
    for (int i = 0; i < N; ++i) {
      q(i) = draw(s.q_min(i), s.q_max(i));
      qd(i) = draw(-s.qd_max(i), s.qd_max(i));
      tau(i) = draw(-r.tau_max(i), r.tau_max(i));
      tau_d(i) = draw(-s.disturbance_max(i), s.disturbance_max(i));
      ref.q(i) = q(i) + draw(-s.e_max(i), s.e_max(i));
      ref.qd(i) = qd(i) + draw(-s.ed_max(i), s.ed_max(i));
      ref.qdd(i) = draw(-s.qdd_max(i), s.qdd_max(i));
    }
    nldo::model::compute_terms(model, data, q, qd, terms);
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) raise(sq::kStepMass, terms.mass(i, j));
    raise_all(sq::kStepNonlinear, terms.nonlinear);
    const V accel = ref.qdd + gains.kv.cwiseProduct(ref.qd - qd) + gains.kp.cwiseProduct(ref.q - q);
    raise_all(sq::kStepCtcAccel, accel);
    raise_all(sq::kStepCtcMassAccel, V(terms.mass * accel));
    const V tau_ctc = nldo::control::computed_torque(terms, gains, ref, q, qd);
    raise_all(sq::kStepCtcTorque, tau_ctc);
    const V y_qd = y.cwiseProduct(qd);
    raise_all(sq::kStepYqd, y_qd);
    const V z = tau_d - y_qd;  // the state whose estimate is tau_d (|tau_d^| <= d)
    raise_all(sq::kStepState, z);
    const V tau_hat = z + y_qd;
    raise_all(sq::kStepEstimate, tau_hat);
    raise_all(sq::kStepCommand, V(tau_ctc - tau_hat));
    Solver solver;
    if (!solver.factor(terms.mass)) continue;  // counted below: the certificate says none fails
    ++out.samples;
    const V w = terms.nonlinear - tau - tau_hat;
    raise_all(sq::kStepResidual, w);
    V x;
    solver.solve(w, x);
    if constexpr (std::is_same_v<Solver, nldo::Ldlt<Qf, N>>) {
      // Ldlt::solve's stages, in its order (a mismatch with its result is counted).
      V t = w;
      for (int i = 0; i < N; ++i) {
        raise(sq::kStepFactorD, solver.d(i));
        raise(sq::kStepFactorDInv, solver.d_inv(i));
        for (int kk = 0; kk < i; ++kk) {
          raise(sq::kStepFactorL, solver.l(i, kk));
          t(i) -= solver.l(i, kk) * t(kk);
          raise(sq::kStepForward, t(i));
        }
      }
      raise_all(sq::kStepForward, t);
      for (int i = 0; i < N; ++i) t(i) = t(i) * solver.d_inv(i);
      raise_all(sq::kStepScaled, t);
      for (int i = N - 1; i >= 0; --i)
        for (int kk = i + 1; kk < N; ++kk) {
          t(i) -= solver.l(kk, i) * t(kk);
          raise(sq::kStepSolve, t(i));
        }
      for (int i = 0; i < N; ++i)
        if (t(i).raw() != x(i).raw()) ++out.solve_mismatches;
    }
    raise_all(sq::kStepSolve, x);
    const V dt_y_x = dt_y.cwiseProduct(x);
    raise_all(sq::kStepDtYx, dt_y_x);
    raise_all(sq::kStepStateNext, V(z + dt_y_x));
  }
  out.events = nldo::ArithmeticEvents<Qf>::count() - events_before;
  return out;
}

// Runs fn(std::integral_constant<int, F>) for the F known at run time, F in [Lo, Hi].
template <int Lo, int Hi, class Fn>
bool at_frac_bits(int f, Fn&& fn) {
  if constexpr (Lo <= Hi) {
    if (f == Lo) {
      fn(std::integral_constant<int, Lo>{});
      return true;
    }
    return at_frac_bits<Lo + 1, Hi>(f, fn);
  }
  return false;
}

nldo::model::ScaraLumped scara_lumped(const Robot& r) {
  nldo::model::ScaraPhysical p;
  const std::vector<double>& v = r.scara;
  p.m1 = v[0]; p.m2 = v[1]; p.m3 = v[2]; p.m4 = v[3];
  p.I1 = v[4]; p.I2 = v[5]; p.I3 = v[6]; p.I4 = v[7];
  p.a1 = v[8]; p.a2 = v[9]; p.x1 = v[10]; p.x2 = v[11]; p.g = v[12];
  return nldo::model::lumped(p);
}

// What a seeded run in the chosen Q<F> reaches is bounded by the certificate, quantity by
// quantity (the certified bound holds |exact| + rounding error, so a Q value above it is a
// violation: no tolerance), no sample saturates, and every named quantity the model's solver
// forms is reached (> 0: the sample is not vacuous).
void expect_certificate_bounds_the_run(const Case& c, const FixedPoint& f, const Reached& got, long samples) {
  ASSERT_TRUE(f.step.present);
  ASSERT_EQ(f.step.items.size(), static_cast<size_t>(sq::kStepQuantities));
  EXPECT_EQ(f.step.unfactored, 0);
  EXPECT_LT(c.spec.fixed_point_margin * f.step.max_magnitude, std::ldexp(1.0, 31 - f.step.frac_bits));
  for (const auto& it : f.step.items) EXPECT_LE(it.bound, f.step.max_magnitude) << it.name;
  EXPECT_EQ(got.samples, samples);  // the certified factor never fails in the box
  EXPECT_EQ(got.events, 0u);
  EXPECT_EQ(got.solve_mismatches, 0);
  const bool ldlt = c.robot.kind == RobotKind::kChain;
  for (int q = 0; q < sq::kStepQuantities; ++q) {
    const bool ldlt_only = q >= sq::kStepFactorL && q <= sq::kStepScaled;
    const double bound = f.step.items[static_cast<size_t>(q)].bound;
    EXPECT_LE(got.v[q], bound) << sq::step_quantity_name(q);
    if (ldlt || !ldlt_only) {
      EXPECT_GT(got.v[q], 0.0) << sq::step_quantity_name(q);
    }
    std::printf("  %-40s certified %-12.6g reached %-12.6g (%.0f %%)\n", sq::step_quantity_name(q), bound,
                got.v[q], bound > 0 ? 100.0 * got.v[q] / bound : 0.0);
  }
}

// The format the PUMA firmware image (firmware/cortex_m/app_config.hpp), the PUMA study
// (nldo_sim::kFixedFracBits) and the closed-loop tests run in: the tool must certify it (this
// target does not link the study, so the requirement is restated here).
constexpr int kPumaFirmwareFracBits = 20;

// The PUMA 560 with drives: the tool's format is the firmware's, certified for the whole step.
TEST(DesignStepCertificate, PumaStepIsCertifiedInTheFirmwaresFormat) {
  const Case c = design("puma560.json", "puma560_beta2.json");
  const FixedPoint f = fixed_point_analysis(c.robot, c.spec, c.b, c.d).value();
  EXPECT_EQ(f.frac_bits, kPumaFirmwareFracBits);
  EXPECT_EQ(f.step.frac_bits, f.frac_bits);
  // The norm bounds (a comparison) would have given a coarser format.
  EXPECT_LT(f.observer_frac_bits, f.frac_bits);
  std::printf("PUMA 560: Q<%d> (norm bounds Q<%d>), every value <= %.6g, %ld boxes analysed\n", f.frac_bits,
              f.observer_frac_bits, f.step.max_magnitude, f.step.leaves);
  constexpr long kSamples = 20000;
  const nldo::model::SerialChain<6, nldo::fixed::Q<kPumaFirmwareFracBits>> model(chain_description<6>(c.robot));
  expect_certificate_bounds_the_run(c, f, seeded_run<kPumaFirmwareFracBits>(model, c.robot, c.spec, c.d, kSamples, 12),
                                    kSamples);
}

// The R-P-R arm (its LDL^T) and the SCARA (its closed-form model and solver) in their chosen
// formats; the run is instantiated for Q<17> .. Q<21> (a format outside fails the test).
TEST(DesignStepCertificate, RprAndScaraStepsBoundASeededRun) {
  constexpr long kSamples = 20000;
  {
    const Case c = design("rpr_arm.json", "rpr_arm_beta3.json");
    const FixedPoint f = fixed_point_analysis(c.robot, c.spec, c.b, c.d).value();
    EXPECT_EQ(f.step.frac_bits, f.frac_bits);
    std::printf("R-P-R: Q<%d> (norm bounds Q<%d>), every value <= %.6g, %ld boxes analysed\n", f.frac_bits,
                f.observer_frac_bits, f.step.max_magnitude, f.step.leaves);
    Reached got;
    const bool ran = at_frac_bits<17, 21>(f.frac_bits, [&](auto fb) {
      constexpr int F = decltype(fb)::value;
      const nldo::model::SerialChain<3, nldo::fixed::Q<F>> model(chain_description<3>(c.robot));
      got = seeded_run<F>(model, c.robot, c.spec, c.d, kSamples, 13);
    });
    ASSERT_TRUE(ran) << "Q<" << f.frac_bits << ">";
    expect_certificate_bounds_the_run(c, f, got, kSamples);
  }
  {
    const Case c = design("scara.json", "scara_beta6.json");
    const FixedPoint f = fixed_point_analysis(c.robot, c.spec, c.b, c.d).value();
    EXPECT_EQ(f.step.frac_bits, f.frac_bits);
    std::printf("SCARA: Q<%d> (norm bounds Q<%d>), every value <= %.6g, %ld boxes analysed\n", f.frac_bits,
                f.observer_frac_bits, f.step.max_magnitude, f.step.leaves);
    Reached got;
    const bool ran = at_frac_bits<17, 21>(f.frac_bits, [&](auto fb) {
      constexpr int F = decltype(fb)::value;
      const nldo::model::Scara<nldo::fixed::Q<F>> model(scara_lumped(c.robot));
      got = seeded_run<F>(model, c.robot, c.spec, c.d, kSamples, 11);
    });
    ASSERT_TRUE(ran) << "Q<" << f.frac_bits << ">";
    expect_certificate_bounds_the_run(c, f, got, kSamples);
  }
}

// The certificate at one format from the core directly: a finer format than the chosen one
// fails (the chosen F is the finest), and a box whose LDL^T is not certified is counted, not
// analysed (no bisection allowed: the PUMA's full box fails the interval factor).
TEST(DesignStepCertificate, TheChosenFormatIsTheFinestAndAnUncertifiedFactorIsCounted) {
  const Case c = design("rpr_arm.json", "rpr_arm_beta3.json");
  const FixedPoint f = fixed_point_analysis(c.robot, c.spec, c.b, c.d).value();
  sq::StepBox<3> box;
  for (int i = 0; i < 3; ++i) {
    box.position_min(i) = c.spec.q_min(i);
    box.position_max(i) = c.spec.q_max(i);
    box.velocity_max(i) = c.spec.qd_max(i);
    box.torque_max(i) = c.robot.tau_max(i);
    box.disturbance_max(i) = c.spec.disturbance_max(i);
    box.qdd_max(i) = c.spec.qdd_max(i);
    box.e_max(i) = c.spec.e_max(i);
    box.ed_max(i) = c.spec.ed_max(i);
    box.kp(i) = c.spec.kp(i);
    box.kd(i) = c.spec.kd(i);
    for (int j = 0; j < 3; ++j) box.y(i, j) = c.d.y(i, j);
  }
  box.period_s = c.spec.period_s;
  Robot boxed = c.robot;
  boxed.q_min = c.spec.q_min;
  boxed.q_max = c.spec.q_max;
  boxed.qd_max = c.spec.qd_max;
  const auto desc = chain_description<3>(boxed);
  auto make = [&desc] { return nldo::model::SerialChain<3, sq::QErrorBound>(desc); };
  sq::StepSplits<3> splits = sq::StepSplits<3>::uniform(1);
  for (int a : c.b.active) splits.position[a] = 3;
  for (int i = 0; i < 3; ++i) splits.bisect[i] = splits.position[i] > 1;
  splits.min_bisections = f.step.min_bisections;
  splits.bisections = f.step.bisections;
  const sq::StepCertificate at = sq::certify_step<3>(make, box, f.step.frac_bits, splits);
  EXPECT_EQ(at.max_magnitude, f.step.max_magnitude);  // the tool reports the core's numbers
  EXPECT_EQ(at.leaves, f.step.leaves);
  for (int q = 0; q < sq::kStepQuantities; ++q)
    EXPECT_EQ(at.bound[q], f.step.items[static_cast<size_t>(q)].bound) << sq::step_quantity_name(q);
  // The certificate's recorded LDL^T stages are Ldlt::solve's operations (the same intervals).
  EXPECT_EQ(at.solve_mismatches, 0);
  const sq::StepCertificate finer = sq::certify_step<3>(make, box, f.step.frac_bits + 1, splits);
  EXPECT_GE(c.spec.fixed_point_margin * finer.max_magnitude, std::ldexp(1.0, 30 - f.step.frac_bits));
  // Without bisection the whole position box in one piece: the interval LDL^T cannot certify
  // the pivots of M^ over it (R-P-R: sigma1 = 0.026 against M^ entries varying by ~4).
  const sq::StepCertificate whole =
      sq::certify_step<3>(make, box, f.step.frac_bits, sq::StepSplits<3>::uniform(1));
  EXPECT_EQ(whole.boxes, 1);
  EXPECT_EQ(whole.unfactored_boxes, 1);
  EXPECT_FALSE(whole.fits());
}

// --- the discrete-time Lyapunov rate -----------------------------------------------------------

// For Y = y I and no delay the certificate has a closed form: P = X, and the rate is set by the
// worse of the two vertices, rho = max(1 - dt y / sigma2, dt y / sigma1 - 1).
double closed_form_rho(double y, double sigma1, double sigma2, double dt) {
  return std::max(std::abs(1.0 - dt * y / sigma2), std::abs(1.0 - dt * y / sigma1));
}

// The SCARA with the paper's Y = 95.8 I: the W-based sampled bound is negative (its dt c term,
// 1/sigma1 = 17.4 and ||Y|| / sigma1 = 1669 times zeta, outweighs Gamma), while the
// discrete-time certificate gives 6.41 /s, which the simulation's decay must not undercut.
TEST(DesignSampledLyapunov, ScaraY95_8HasAPositiveSampledRateThatTheSimulationKeeps) {
  Case c = design("scara.json", "scara_beta6.json", "\"method\": \"given\", \"y\": 95.8");
  const double s1 = c.b.sigma1.bound, s2 = c.b.sigma2.bound, dt = c.spec.period_s;
  ASSERT_TRUE(c.d.sl_valid);
  // P = I (of the reduced problem) attains the vertices' spectral radius, the lower bound for
  // every P: no bisection step, and rho equal to the closed form up to the rounding of the few
  // operations that form it (1e-14 relative).
  EXPECT_NEAR(c.d.sl_rho, closed_form_rho(95.8, s1, s2, dt), 1e-14);
  EXPECT_EQ(c.d.sl_rho, c.d.sl_spectral_lower);
  EXPECT_GT(c.d.rate_sampled_lmi, 0.0);
  EXPECT_LT(c.d.rate_sampled_data, 0.0);  // the W bound: no guarantee
  // No certificate can claim more than the slowest frozen mode, y / sigma2 in continuous time.
  EXPECT_LE(c.d.rate_sampled_lmi, -std::log(1.0 - dt * 95.8 / s2) / dt * (1 + 1e-12));
  const VerifyResult v =
      verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, VerifyOptions{}).value();
  std::printf(
      "SCARA Y = 95.8 I: continuous %.4g, sampled W %.4g, sampled Lyapunov %.4g | measured ||e||_X "
      "%.4g,"
      " sqrt(W) %.4g /s, excess %.3g\n",
      c.d.rate_certified, c.d.rate_sampled_data, c.d.rate_sampled_lmi, v.rate_measured_p,
      v.rate_measured, v.envelope_excess_p);
  // The envelope ||e_k||_X <= env_k is a theorem for this loop (verify_loop_impl.hpp): any excess
  // > 0 is a violation. Above its floor the envelope decays at rho per period, so the fitted
  // decay of ||e||_X over that window must be at least the certified rate.
  EXPECT_TRUE(v.p_envelope);
  EXPECT_FALSE(v.w_envelope);
  EXPECT_LE(v.envelope_excess_p, 0.0);
  EXPECT_GE(v.rate_measured_p, c.d.rate_sampled_lmi);
  EXPECT_GT(v.window_samples, 200);
  EXPECT_TRUE(v.in_workspace);
  EXPECT_EQ(v.faults, 0u);
}

// With one period of actuation delay the reduced state is [e; e-], P2 is 2 x 2 and CSDP finds
// it; the certified rho must be what P2 gives at every mu between the vertices (the Schur form
// is affine in mu, so the vertices suffice) and no better than the vertices' spectral radius.
TEST(DesignSampledLyapunov, DelayUsesTheTwoByTwoLmiAndHoldsBetweenTheVertices) {
  Case c = design("scara.json", "scara_beta6.json",
                  "\"method\": \"given\", \"y\": 40, \"actuation_delay_periods\": 1");
  ASSERT_TRUE(c.d.sl_valid);
  ASSERT_EQ(c.d.sl_p2.rows(), 2);
  EXPECT_GT(c.d.sl_lmi_solves, 0);
  EXPECT_LT(c.d.sl_rho, 1.0);
  EXPECT_GE(c.d.sl_rho, c.d.sl_spectral_lower);
  const double dt = c.spec.period_s;
  const MatrixXd& p = c.d.sl_p2;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = -1e300;
  for (int k = 0; k <= 200; ++k) {
    const double t = k <= 1 ? k : u(rng);
    const double mu = c.d.sl_mu_min + t * (c.d.sl_mu_max - c.d.sl_mu_min);
    MatrixXd a(2, 2);
    a << 1.0, -dt * mu, 1.0, 0.0;
    // rho^2 P - A' P A >= 0: its least eigenvalue, relative to ||P|| (the check is in doubles
    // on entries of size ||P||: 1e-12 relative).
    const MatrixXd g = c.d.sl_rho * c.d.sl_rho * p - a.transpose() * p * a;
    worst = std::max(worst, -linalg::symmetric_eigenvalues(g)(0) / linalg::spectral_norm(p));
  }
  EXPECT_LE(worst, 1e-12);
  std::printf(
      "SCARA Y = 40 I, one period of delay: rho %.9f (vertex spectral radius %.9f), rate %.4g /s, "
      "%d CSDP solves\n",
      c.d.sl_rho, c.d.sl_spectral_lower, c.d.rate_sampled_lmi, c.d.sl_lmi_solves);
}

// The design objective: Y = y I with the largest certified sampled rate. Without delay its
// optimum balances the two vertices, y* = 2 / (dt (1/sigma1 + 1/sigma2)); the golden search
// ends within 1e-6 y_hi of it (y_hi = 2 sigma1 / dt, 1.004 y*). rho is piecewise linear in y
// with slopes of at most dt / sigma1, so rho is within 1e-6 y_hi dt / sigma1 = 2e-6 of the
// optimum, the rate within 2e-6 / (rho dt) = 2.1e-3 /s below it (never above). The simulation
// must keep the rate.
TEST(DesignSampledLyapunov, MaxSampledRateObjectiveMeetsBetaInSimulation) {
  Case c = design("scara.json", "scara_beta6.json", "\"method\": \"sampled_max_rate\"");
  const double s1 = c.b.sigma1.bound, s2 = c.b.sigma2.bound, dt = c.spec.period_s;
  const double y_star = 2.0 / (dt * (1.0 / s1 + 1.0 / s2));
  EXPECT_NEAR(c.d.y(0, 0), y_star, 1.01e-6 * 2.0 * s1 / dt);
  EXPECT_GE(c.d.rate_sampled_lmi, c.spec.beta);
  const double best = -std::log(closed_form_rho(y_star, s1, s2, dt)) / dt;
  EXPECT_LE(c.d.rate_sampled_lmi, best + 1e-9);
  EXPECT_GE(c.d.rate_sampled_lmi, best - 2.2e-3);
  EXPECT_TRUE(c.d.sd_ok);
  EXPECT_GE(c.d.rate_certified, 0.0);  // (29) holds too: the continuous guarantee exists
  const VerifyResult v =
      verify_in_simulation(c.models, c.robot, c.spec, c.b, c.d, VerifyOptions{}).value();
  std::printf(
      "SCARA sampled_max_rate: y %.6g, continuous %.4g, sampled Lyapunov %.4g | measured ||e||_X "
      "%.4g /s,"
      " excess %.3g\n",
      c.d.y(0, 0), c.d.rate_certified, c.d.rate_sampled_lmi, v.rate_measured_p,
      v.envelope_excess_p);
  EXPECT_LE(v.envelope_excess_p, 0.0);
  EXPECT_GE(v.rate_measured_p, c.d.rate_sampled_lmi);
  EXPECT_GE(v.rate_measured_p, c.spec.beta);
  EXPECT_TRUE(v.in_workspace);
  EXPECT_EQ(v.faults, 0u);
}

TEST(DesignSampledLyapunov, MaxSampledRateRefusesABetaItCannotReachAndOptimisesWithDelay) {
  // Without delay the best rate is -ln(rho(y*)) / dt = 7.66 /s for the SCARA: beta = 50 is refused.
  const Robot r = load_robot(kRobots + "/scara.json").value();
  std::string text = read(kSpecs + "/scara_beta6.json");
  text = text.substr(0, text.rfind('}')) + ", \"method\": \"sampled_max_rate\", \"beta\": 50}";
  const Spec s = parse_spec(text, "spec", r).value();
  const auto models = make_models(r, false);
  const Bounds b = compute_bounds(models, s.q_min, s.q_max, s.qd_max, s.grid_points).value();
  const Result<Design> refused = design_observer(models, r, s, b);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().message.find("below beta = 50"), std::string::npos)
      << refused.error().message;
  // With one period of delay: the found y is no worse than its neighbours 1 % away.
  Case c =
      design("scara.json", "scara_beta6.json",
             "\"method\": \"sampled_max_rate\", \"beta\": 0.01, \"actuation_delay_periods\": 1");
  EXPECT_TRUE(c.d.sd_ok);
  const double y = c.d.y(0, 0);
  for (double f : {0.99, 1.01}) {
    Design other = c.d;
    other.y = f * y * MatrixXd::Identity(4, 4);
    sampled_rate_certificate(c.spec, c.b, other);
    // Both are certified with rho resolved to 1e-12 (rates to 1e-9 /s); the search's own
    // resolution (1e-6 y_hi in y) is far inside 1 %.
    EXPECT_LE(other.rate_sampled_lmi, c.d.rate_sampled_lmi + 1e-6);
  }
  std::printf("SCARA sampled_max_rate, one period of delay: y %.5g, rate %.4g /s\n", y,
              c.d.rate_sampled_lmi);
}

}  // namespace
