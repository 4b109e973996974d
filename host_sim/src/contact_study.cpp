// The contact study's runs (nldo_sim/contact_study.hpp). Host code: the design tool's dynamic
// Eigen types are used for the thresholds, fixed-size types in the loop.
#include "nldo_sim/contact_study.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "contact_thresholds.hpp"
#include "design.hpp"
#include "nldo/contact/collision_detector.hpp"
#include "nldo/contact/momentum_observer.hpp"
#include "nldo/contact/momentum_terms.hpp"
#include "nldo/contact/wrench_estimator.hpp"
#include "nldo/core/constants.hpp"
#include "nldo/model/chain_jacobian.hpp"
#include "nldo/model/dynamics_terms.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/scara_chain.hpp"
#include "nldo/model/serial_chain.hpp"
#include "nldo/observer/disturbance_observer.hpp"
#include "nldo_hal/sim/rigid_plant.hpp"
#if NLDO_CONTACT_HAVE_KDL
#include "nldo_sim/kdl_contact.hpp"
#endif

namespace nldo::sim::contact_study {

const char* arm_name(Arm a) { return a == Arm::kScara ? "scara" : "puma"; }
const char* estimator_name(int e) { return e == 0 ? "nldo" : e == 1 ? "momentum" : "kdl"; }

bool kdl_available() {
#if NLDO_CONTACT_HAVE_KDL
  return true;
#else
  return false;
#endif
}

void obstacle_force(const Obstacle& o, const double* x, const double* v, double* f) {
  double r[3], dist2 = 0;
  for (int k = 0; k < 3; ++k) {
    r[k] = x[k] - o.center[k];
    dist2 += r[k] * r[k];
  }
  const double dist = std::sqrt(dist2);
  f[0] = f[1] = f[2] = 0.0;
  if (!(dist < o.radius) || dist == 0.0) return;
  double n[3], nv = 0;
  for (int k = 0; k < 3; ++k) {
    n[k] = r[k] / dist;
    nv += n[k] * v[k];
  }
  const double push = std::max(0.0, o.stiffness * (o.radius - dist) - o.damping * nv);  // d' = -n.v
  for (int k = 0; k < 3; ++k) f[k] = n[k] * push;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

std::vector<RocPoint> roc(const StudyResult& r, int e, const std::vector<double>& scales) {
  std::vector<RocPoint> out;
  for (double s : scales) {
    int free = 0, fa = 0, contact = 0, det = 0;
    for (const RunRecord& run : r.runs) {
      if (run.contact) {
        ++contact;
        det += run.est[e].peak_ratio > s;
      } else {
        ++free;
        fa += run.est[e].peak_ratio > s;
      }
    }
    out.push_back({s, free ? static_cast<double>(fa) / free : 0.0, contact ? static_cast<double>(det) / contact : 0.0});
  }
  return out;
}

namespace {

using nldo_design::ContactThresholds;
using nldo_design::VectorXd;

// The arm: its chain, gains, the unmodelled friction's bound, the payload, the design files.
template <int N>
struct ArmSpec {
  model::ChainDescription<N> desc;
  double y_compensation;
  double kp, kv;
  double coulomb[N], viscous[N];
  double payload_kg;        // default maximum
  double payload_offset_z;  // on the last link's z axis
  double contact_point_tip[3];
  double stiffness, damping;
  double push_force[2];     // N range of the pushes
  const char* robot_file;
  const char* spec_file;
  bool prismatic_step_um[N];  // joint measured in m with a 1 um encoder
};

ArmSpec<6> puma_spec() {
  ArmSpec<6> a{};
  a.desc = model::puma560_with_drives_description();
  a.y_compensation = 23.2;  // the design tool's compensation design (docs/studies.md)
  a.kp = 100;
  a.kv = 20;
  const double fc[6] = {4.0, 5.0, 3.0, 0.8, 0.8, 0.8}, fv[6] = {2.5, 3.0, 2.0, 0.4, 0.4, 0.4};
  for (int i = 0; i < 6; ++i) {
    a.coulomb[i] = fc[i];
    a.viscous[i] = fv[i];
  }
  a.payload_kg = 2.0;
  a.payload_offset_z = 0.1;
  a.contact_point_tip[2] = 0.1;
  a.stiffness = 5e4;
  a.damping = 300;
  a.push_force[0] = 20;
  a.push_force[1] = 150;
  a.robot_file = "robots/puma560.json";
  a.spec_file = "specs/puma560_beta2.json";
  return a;
}

ArmSpec<4> scara_spec() {
  ArmSpec<4> a{};
  a.desc = model::scara_chain_description(model::ScaraPhysical{});
  // Not the paper's 95.8 I: at 1 kHz that gain's fast mode rings (dt y / sigma1 = 1.67), and
  // with the backward-difference velocity of a real encoder (half a sample late) the loop
  // diverges (the section 5 study measures the velocity exactly). At the monotone limit
  // (57 I, y <= sigma1 / dt = 57.4) a few full-speed runs still leave the velocity box; 30 I
  // (rate 2 /s) keeps every run in it.
  a.y_compensation = 30.0;
  a.kp = 100;
  a.kv = 20;
  const double fc[4] = {2.0, 1.5, 3.0, 0.2}, fv[4] = {1.0, 0.8, 5.0, 0.05};
  for (int i = 0; i < 4; ++i) {
    a.coulomb[i] = fc[i];
    a.viscous[i] = fv[i];
  }
  a.payload_kg = 2.0 / 9.81;  // the 2 N of (64)
  a.payload_offset_z = 0.0;
  a.stiffness = 2e4;
  a.damping = 100;
  a.push_force[0] = 5;
  a.push_force[1] = 60;
  a.robot_file = "robots/scara.json";
  a.spec_file = "specs/scara_beta6.json";
  a.prismatic_step_um[2] = true;
  return a;
}

template <int N>
model::ChainDescription<N> plant_description(const model::ChainDescription<N>& nominal, double d, double payload,
                                             double offset) {
  model::ChainDescription<N> p = nominal;
  for (int i = 0; i < N; ++i) {
    model::LinkDescription& l = p.links[i];
    l.mass *= 1.0 + d;
    l.inertia.xx *= 1.0 + d;
    l.inertia.yy *= 1.0 + d;
    l.inertia.zz *= 1.0 + d;
    l.inertia.xy *= 1.0 + d;
    l.inertia.xz *= 1.0 + d;
    l.inertia.yz *= 1.0 + d;
    l.armature *= 1.0 + d;
  }
  if (payload > 0.0) {  // a point mass on the last link's z axis, merged (parallel axes)
    model::LinkDescription& l = p.links[N - 1];
    const double m = l.mass + payload;
    const double zc = (l.mass * l.com.z + payload * offset) / m;
    const double dl = l.com.z - zc, dp = offset - zc;
    const double shift = l.mass * dl * dl + payload * dp * dp;
    l.inertia.xx += shift;
    l.inertia.yy += shift;
    l.com.z = zc;
    l.mass = m;
  }
  return p;
}

// Minimum-jerk move q0 -> q1 in tm, back to q0 in tm, holding before (hold) and after.
template <int N>
struct Reference {
  Vec<double, N> q0, q1;
  double hold = 0, tm = 1;
  void at(double t, Vec<double, N>& q, Vec<double, N>& qd, Vec<double, N>& qdd) const {
    double s = 0, sd = 0, sdd = 0, sign = 1;
    double u = t - hold;
    if (u > tm) {
      u -= tm;
      sign = -1;
      if (u > tm) u = tm;
    }
    if (u > 0.0) {
      const double x = u / tm;
      s = x * x * x * (10 - 15 * x + 6 * x * x);
      sd = 30 * x * x * (1 - x) * (1 - x) / tm;
      sdd = 60 * x * (1 - 3 * x + 2 * x * x) / (tm * tm);
    }
    const Vec<double, N> dq = q1 - q0;
    if (sign > 0) {
      q = q0 + s * dq;
    } else {
      q = q1 - s * dq;
    }
    qd = sign * sd * dq;
    qdd = sign * sdd * dq;
  }
  double end_of_motion() const { return hold + 2 * tm; }
};

template <int N>
Reference<N> random_reference(const nldo_design::Spec& spec, std::mt19937_64& rng, double hold) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Reference<N> r;
  r.hold = hold;
  for (int i = 0; i < N; ++i) {
    const double lo = spec.q_min(i), hi = spec.q_max(i), mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
    // inside the middle 60 % of the box (the move stays in the box the bounds hold on)
    r.q0(i) = mid + half * 0.6 * (2 * u(rng) - 1);
    r.q1(i) = mid + half * 0.6 * (2 * u(rng) - 1);
  }
  // Peak speed of the minimum-jerk profile: 1.875 |dq| / tm; 0.9 of the box on the leading joint.
  // At least 1 s: the jerk 60 |dq| / tm^3 sets the torque rate, hence the model-error part of
  // the disturbance rate the thresholds must cover (a short move at full speed is all jerk).
  double tm = 1.0;
  for (int i = 0; i < N; ++i) tm = std::max(tm, 1.875 * std::abs(r.q1(i) - r.q0(i)) / (0.9 * spec.qd_max(i)));
  r.tm = tm;
  return r;
}

// Per channel, the last `debounce` ratios; the debounced ratio is their minimum (a channel is
// above scale s for `debounce` samples iff that minimum exceeds s).
template <int N>
struct DebouncedPeak {
  int debounce = 3, filled = 0, head = 0;
  double ring[N][16]{};
  double peak = 0;
  void add(const Vec<double, N>& ratio) {
    for (int i = 0; i < N; ++i) ring[i][head] = ratio(i);
    head = (head + 1) % debounce;
    filled = std::min(filled + 1, debounce);
    if (filled < debounce) return;
    for (int i = 0; i < N; ++i) {
      double m = ring[i][0];
      for (int k = 1; k < debounce; ++k) m = std::min(m, ring[i][k]);
      peak = std::max(peak, m);
    }
  }
};

template <int N>
contact::DetectorConfig<N> detector_config(const ContactThresholds& t, int estimator) {
  contact::DetectorConfig<N> c;
  for (int l = 0; l < 2; ++l)
    for (int i = 0; i < N; ++i) {
      c.level[l].static_part(i) = t.level[l].static_part(i);
      c.level[l].velocity_gain(i) = t.level[l].velocity_gain(i);
      c.level[l].model_gain(i) = t.level[l].model_gain(i);
    }
  c.debounce_samples = t.debounce_samples;
  c.estimator = estimator == 0 ? contact::EstimatorId::kNldo : contact::EstimatorId::kMomentumObserver;
  return c;
}

template <int N>
Vec<double, N> threshold_of(const ContactThresholds& t, const Vec<double, N>& qd, const Vec<double, N>& u) {
  Vec<double, N> th;
  for (int i = 0; i < N; ++i)
    th(i) = t.level[0].static_part(i) + t.level[0].velocity_gain(i) * std::abs(qd(i)) +
            t.level[0].model_gain(i) * std::abs(u(i));
  return th;
}

struct Contact {
  bool on = false, impact = false;
  int link = -1;
  double point[3] = {0, 0, 0};  // in frame `link`
  Obstacle obstacle;
  double push_dir[3] = {0, 0, 0}, push_force = 0, push_start = 0, push_ramp = 0.3;
};

template <int N>
struct Rig {
  using Chain = model::SerialChain<N, double>;
  using V = Vec<double, N>;
  const ArmSpec<N>& arm;
  const StudyOptions& opt;
  const nldo_design::Spec& spec;
  const ContactThresholds* th[kEstimators];
  const nldo_design::MatrixXd& y_det;  // the detection NLDO's Y = y Mbar
  double arming_s;
  double settle_rate = 1.0;  // the compensation observer's slowest rate, y / sigma2
  double y_comp = 1.0;
  int ne = 2;             // estimators run: 3 with KDL's (kKdl)
  double kdl_gain = 0;    // KDL's one estimation gain: the momentum observer's K
#if NLDO_CONTACT_HAVE_KDL
  sim::KdlContact* kdl = nullptr;  // the nominal chain with its armature
#endif
  Chain nominal;
  model::ChainJacobian<N, double> jac;
  contact::RecursiveChainMomentumModel<N, double> momentum;
  V encoder_step;

  Rig(const ArmSpec<N>& a, const StudyOptions& o, const nldo_design::Spec& s, const ContactThresholds* t0,
      const ContactThresholds* t1, const nldo_design::MatrixXd& y, double arm_s)
      : arm(a), opt(o), spec(s), th{t0, t1, t1}, y_det(y), arming_s(arm_s), nominal(a.desc), jac(a.desc),
        momentum(nominal, a.desc) {
    for (int i = 0; i < N; ++i)
      encoder_step(i) = a.prismatic_step_um[i] ? 1e-6 : 2.0 * kPi / std::pow(2.0, o.encoder_bits);
  }

  // Base-frame position and velocity of the contact point, and its 3 x N linear Jacobian.
  void point_state(const Chain& chain, typename Chain::Data& d, const V& q, const V& qd, const Contact& c, double* x,
                   double* v, Mat<double, 3, N>* jl = nullptr) const {
    chain.update_configuration(d, q);
    Mat<double, 6, N> J;
    jac.jacobian(d, c.link, model::Point3<double>{c.point[0], c.point[1], c.point[2]}, J);
    model::Point3<double> p;
    jac.position(d, c.link, model::Point3<double>{c.point[0], c.point[1], c.point[2]}, p);
    x[0] = p.x;
    x[1] = p.y;
    x[2] = p.z;
    const Vec<double, 3> vv = J.template topRows<3>() * qd;
    for (int k = 0; k < 3; ++k) v[k] = vv(k);
    if (jl) *jl = J.template topRows<3>();
  }

  RunRecord run(int index, bool with_contact, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    RunRecord rec;
    rec.index = index;
    rec.contact = with_contact;
    const double payload_max = opt.payload_max >= 0 ? opt.payload_max : arm.payload_kg;
    rec.payload_kg = payload_max * u01(rng);
    rec.friction_scale = 0.5 + 0.5 * u01(rng);
    rec.model_error = opt.model_error * (2 * u01(rng) - 1);
    const Reference<N> ref = random_reference<N>(spec, rng, arming_s + 0.05);
    const double T = opt.period_s;
    const auto pdesc = plant_description<N>(arm.desc, rec.model_error, rec.payload_kg, arm.payload_offset_z);
    Chain plant_chain(pdesc);
    RigidPlant<Chain> plant(plant_chain);
    typename RigidPlant<Chain>::State s0;
    V qd0, qdd0;
    ref.at(0.0, s0.q, qd0, qdd0);
    s0.qd.setZero();
    plant.set_state(s0);

    Contact c;
    double duration = ref.end_of_motion() + 0.4;
    if (with_contact) {
      c.on = true;
      c.impact = index % 2 == 0;
      rec.impact = c.impact;
      if (c.impact) {
        // a link with a lever: PUMA links 2..6, SCARA links 1, 2, 4 (joint 3 is vertical)
        const int links_puma[5] = {1, 2, 3, 4, 5}, links_scara[3] = {0, 1, 3};
        c.link = N == 6 ? links_puma[rng() % 5] : links_scara[rng() % 3];
      } else {
        c.link = N - 1;
      }
      // The point: along the link towards the next frame's origin (last link: the tool point).
      typename Chain::Data d{};
      nominal.update_configuration(d, ref.q1);
      if (c.link < N - 1) {
        model::LinkPose<double> pl, pn;
        jac.pose(d, c.link, pl);
        jac.pose(d, c.link + 1, pn);
        const double f = 0.4 + 0.6 * u01(rng);
        const double dx[3] = {pn.origin.x - pl.origin.x, pn.origin.y - pl.origin.y, pn.origin.z - pl.origin.z};
        for (int r = 0; r < 3; ++r)
          c.point[r] = f * (pl.rotation[0][r] * dx[0] + pl.rotation[1][r] * dx[1] + pl.rotation[2][r] * dx[2]);
      } else {
        for (int r = 0; r < 3; ++r) c.point[r] = arm.contact_point_tip[r];
      }
      if (c.impact) {
        // the crossing: a random time in the moving part of the first move (s in [0.2, 0.8])
        const double tc = ref.hold + ref.tm * (0.25 + 0.5 * u01(rng));
        V q, qd, qdd;
        ref.at(tc, q, qd, qdd);
        double x[3], v[3];
        typename Chain::Data dd{};
        point_state(nominal, dd, q, qd, c, x, v);
        const double sp = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        if (sp < 1e-3) {  // the point does not move: push instead
          c.impact = false;
        } else {
          // the ball's surface touches the path at x, in front of the motion
          for (int k = 0; k < 3; ++k) c.obstacle.center[k] = x[k] + c.obstacle.radius * v[k] / sp;
          c.obstacle.stiffness = arm.stiffness;
          c.obstacle.damping = arm.damping;
        }
        rec.impact = c.impact;
      }
      if (!c.impact) {
        c.link = N - 1;
        for (int r = 0; r < 3; ++r) c.point[r] = arm.contact_point_tip[r];
        std::normal_distribution<double> g(0.0, 1.0);
        double n = 0;
        for (int k = 0; k < 3; ++k) {
          c.push_dir[k] = g(rng);
          n += c.push_dir[k] * c.push_dir[k];
        }
        for (int k = 0; k < 3; ++k) c.push_dir[k] /= std::sqrt(n);
        c.push_force = arm.push_force[0] + (arm.push_force[1] - arm.push_force[0]) * u01(rng);
        // quasi-static: the baseline after, and the estimate at the end of, the time the slowest
        // of the estimators and the compensation loop (whose slow mode lets the arm creep back
        // under the push, with Coulomb friction) takes to settle
        const double settle = 8.0 / std::min(std::min(th[0]->rate, th[1]->rate), settle_rate);
        c.push_start = ref.end_of_motion() + settle + 0.3 * u01(rng);
        duration = c.push_start + c.push_ramp + settle;
      }
      rec.link = c.link;
    }

    // Estimators and detectors.
    observer::DisturbanceObserver<double, N> comp, det;
    observer::ObserverConfig<N> oc;
    oc.period_s = T;
    oc.y = y_comp * SquareMat<double, N>::Identity();
    contact::MomentumObserver<double, N> mo;
    observer::ObserverConfig<N> mc;
    mc.period_s = T;
    mc.y.setZero();
    for (int i = 0; i < N; ++i) mc.y(i, i) = th[1]->momentum_gain(i);
    contact::CollisionDetector<double, N> detector[kEstimators];
    bool configured = comp.configure(oc) == observer::ConfigError::kNone;
    for (int e = 0; e < ne; ++e) configured = configured && detector[e].configure(detector_config<N>(*th[e], e)).ok();
    DebouncedPeak<N> peak[kEstimators];
    for (int e = 0; e < ne; ++e) peak[e].debounce = th[e]->debounce_samples;
    contact::WrenchEstimator<double, 3, N> wrench;
    contact::WrenchConfig wc;
    wc.damping_max = 0.05;
    wc.singular_threshold = 0.05;
    configured = configured && wrench.configure(wc).ok();
    configured = configured && mo.configure(mc) == contact::MomentumConfigError::kNone;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j < N; ++j) oc.y(i, j) = y_det(i, j);
    configured = configured && det.configure(oc) == observer::ConfigError::kNone;
    if (!configured) {  // the thresholds and gains come from the design tool: a refusal is a bug
      rec.stable = false;
      return rec;
    }

    typename Chain::Data data{}, pdata{};
    model::DynamicsTerms<double, N> terms{};
    V q_prev_m = V::Zero(), tau_comp = V::Zero(), baseline[kEstimators], baseline_sum[kEstimators], end_sum[kEstimators];
    for (auto& b : baseline) b.setZero();
    for (auto& b : baseline_sum) b.setZero();
    for (auto& b : end_sum) b.setZero();
    long baseline_n = 0, end_n = 0;
    bool reflex = false;
    double contact_force_now[3] = {0, 0, 0};
    std::uniform_real_distribution<double> noise(-opt.noise_amplitude, opt.noise_amplitude);
    const long samples = static_cast<long>(std::ceil(duration / T));
    const long force_window = static_cast<long>(std::lround(kForceWindowS / T));
    // Detection window after the first contact: 300 ms for an impact (above the slowest
    // latency bound, the SCARA's 125 ms at 3x), the whole push.
    const double window_s = c.impact ? 0.3 : 1e9;
    // per estimator: its k (against its own thresholds) and when the true ratio reached it
    double k_first[kEstimators] = {0, 0, 0}, k_peak_time[kEstimators] = {0, 0, 0};
    bool force_logged = false;

    // The contact force at a plant state (every RK4 stage), written to the last-force slot.
    auto external = [&](double t, const V& q, const V& qd) -> V {
      V tau = V::Zero();
      for (int i = 0; i < N; ++i)
        tau(i) = -rec.friction_scale * (arm.coulomb[i] * std::tanh(qd(i) / 0.01) + arm.viscous[i] * qd(i));
      if (!c.on) return tau;
      double f[3] = {0, 0, 0};
      Mat<double, 3, N> jl;
      double x[3], v[3];
      point_state(plant_chain, pdata, q, qd, c, x, v, &jl);
      if (c.impact) {
        obstacle_force(c.obstacle, x, v, f);
      } else if (t >= c.push_start) {
        const double a = std::min(1.0, (t - c.push_start) / c.push_ramp);
        for (int k = 0; k < 3; ++k) f[k] = a * c.push_force * c.push_dir[k];
      }
      for (int k = 0; k < 3; ++k) contact_force_now[k] = f[k];
      return tau + jl.transpose() * Vec<double, 3>(f[0], f[1], f[2]);
    };

    for (long k = 0; k < samples; ++k) {
      const double t = k * T;
      if (opt.progress && k % 2000 == 0) opt.progress(static_cast<double>(k) / samples);
      // Measurement.
      const auto& st = plant.state();
      V qm, qdm;
      for (int i = 0; i < N; ++i) qm(i) = std::round((st.q(i) + noise(rng)) / encoder_step(i)) * encoder_step(i);
      qdm = k == 0 ? V(V::Zero()) : V((qm - q_prev_m) / T);
      q_prev_m = qm;
      for (int i = 0; i < N; ++i)
        rec.max_velocity_ratio = std::max(rec.max_velocity_ratio, std::abs(st.qd(i)) / spec.qd_max(i));
      // Controller.
      V qr, qdr, qddr;
      ref.at(t, qr, qdr, qddr);
      model::compute_terms(nominal, data, qm, qdm, terms);
      V u;
      if (reflex) {
        typename Chain::Data gd{};
        model::DynamicsTerms<double, N> g{};
        model::compute_terms(nominal, gd, qm, V(V::Zero()), g);
        u = g.nonlinear;  // gravity alone: zero stiffness, no damping, no compensation
      } else {
        u = terms.mass * (qddr + arm.kv * (qdr - qdm) + arm.kp * (qr - qm)) + terms.nonlinear - tau_comp;
      }
      if (!u.allFinite()) {
        rec.stable = false;
        break;
      }
      // Estimators on the same sample.
      comp.update(terms, qdm, u);
      tau_comp = comp.estimate(qdm);
      det.update(terms, qdm, u);
      mo.update(momentum, data, qm, qdm, u);
      // KDL's estimator on the same (q_m, qd_m, u): started at the first sample from the
      // measured state (its momentum offset), one JntToExtWrench per sample.
      V tau_kdl = V::Zero();
#if NLDO_CONTACT_HAVE_KDL
      if (ne > kKdl) {
        if (k == 0 && !kdl->start_estimator(1.0 / T, kdl_gain, qm.data(), qdm.data())) ++rec.kdl_errors;
        if (kdl->estimator_step(qm.data(), qdm.data(), u.data(), tau_kdl.data()) != 0) ++rec.kdl_errors;
      }
#endif
      const V est[kEstimators] = {det.estimate(qdm), mo.estimate(qdm), tau_kdl};
      // True external torque at the sample (from the state at the sample).
      V tau_ext_true = V::Zero();
      double fmag = 0;
      if (c.on) {
        const V tau_f = external(t, st.q, st.qd);
        V fr;
        for (int i = 0; i < N; ++i)
          fr(i) = -rec.friction_scale * (arm.coulomb[i] * std::tanh(st.qd(i) / 0.01) + arm.viscous[i] * st.qd(i));
        tau_ext_true = tau_f - fr;
        fmag = std::sqrt(contact_force_now[0] * contact_force_now[0] + contact_force_now[1] * contact_force_now[1] +
                         contact_force_now[2] * contact_force_now[2]);
        if (fmag > 0.0 && rec.contact_time_s < 0) rec.contact_time_s = t;
        if (rec.reaction_time_s < 0)
          rec.peak_force_before = std::max(rec.peak_force_before, fmag);
        else
          rec.peak_force_after = std::max(rec.peak_force_after, fmag);
        if (rec.reaction_time_s >= 0 && t <= rec.reaction_time_s + 0.2) rec.force_200ms_after = fmag;
      }
      // Detection (armed after the arming time).
      if (t >= arming_s) {
        for (int e = 0; e < ne; ++e) {
          const V thv = threshold_of<N>(*th[e], qdm, u);
          const V ratio = est[e].cwiseAbs().cwiseQuotient(thv);
          const bool in_window = !c.on || (rec.contact_time_s >= 0 && t <= rec.contact_time_s + window_s);
          if (in_window) peak[e].add(ratio);
          const V kx = tau_ext_true.cwiseAbs().cwiseQuotient(thv);
          if (rec.contact_time_s >= 0 && t <= rec.contact_time_s + kExcessWindowS) {
            double& kk = k_first[e];
            if (kx.maxCoeff() > kk) {
              kk = kx.maxCoeff();
              k_peak_time[e] = t - rec.contact_time_s;
            }
          }
          const auto step = detector[e].step(static_cast<std::uint32_t>(k), est[e], qdm, u);
          for (int j = 0; j < step.event_count; ++j) {
            const auto& ev = step.events[j];
            if (ev.kind != contact::EventKind::kOnset) continue;
            const int lvl = ev.level == contact::ContactLevel::kContact ? 0 : 1;
            ++rec.est[e].onsets[lvl];
            if (lvl == 0 && c.on && !rec.est[e].detected && rec.contact_time_s >= 0 &&
                t <= rec.contact_time_s + window_s) {
              rec.est[e].detected = true;
              rec.est[e].latency_s = t - rec.contact_time_s;
              rec.est[e].isolated_link = ev.isolated_link;
              // what a perfect estimate would isolate: the most distal joint whose true
              // external torque is above its threshold at this sample
              for (int i = N - 1; i >= 0; --i)
                if (kx(i) > 1.0) {
                  rec.est[e].expected_link = i;
                  break;
                }
            }
            if (lvl == 1 && e == 0 && c.on && c.impact && !reflex) {
              reflex = true;
              rec.reaction_time_s = t;
            }
          }
        }
      }
      // Pushes: the baseline over the window just before the push, the quasi-static estimate
      // over the window at the end (both quasi-static: the mean removes the measurement noise
      // that the estimators pass, more the faster they are, not the estimate's bias).
      if (c.on && !c.impact) {
        if (t < c.push_start && t >= c.push_start - kForceWindowS) {
          for (int e = 0; e < ne; ++e) baseline_sum[e] += est[e];
          ++baseline_n;
        }
        if (k >= samples - force_window) {
          for (int e = 0; e < ne; ++e) end_sum[e] += est[e];
          ++end_n;
        }
        if (k == samples - 1 && !force_logged) {
          for (int e = 0; e < ne; ++e) baseline[e] = baseline_sum[e] / std::max<long>(1, baseline_n);
          force_logged = true;
          Mat<double, 3, N> jl;
          double x[3], v[3];
          point_state(nominal, pdata, qm, qdm, c, x, v, &jl);
          for (int e = 0; e < ne; ++e) {
            contact::WrenchEstimate<double, 3> w;
            const V tau_ext = end_sum[e] / std::max<long>(1, end_n) - baseline[e];
            if (wrench.estimate(jl, tau_ext, w) != contact::WrenchError::kNone) continue;
            double err = 0, fn = 0;
            for (int r = 0; r < 3; ++r) {
              const double ft = c.push_force * c.push_dir[r];
              err += (w.wrench(r) - ft) * (w.wrench(r) - ft);
              fn += ft * ft;
            }
            (e == 0 ? rec.force_error_rel : e == 1 ? rec.force_error_rel_mo : rec.force_error_rel_kdl) =
                std::sqrt(err / fn);
            rec.sigma_min = w.sigma_min;
          }
          rec.force_true = c.push_force;
        }
      }
      plant.advance(u, T, opt.substeps, [&](double ts, const V& q, const V& qd) { return external(ts, q, qd); });
      if (!plant.state().q.allFinite()) {
        rec.stable = false;
        break;
      }
    }
    rec.k_excess = k_first[0];
    rec.k_excess_mo = k_first[1];
    for (int e = 0; e < ne; ++e) {
      rec.est[e].peak_ratio = peak[e].peak;
      for (int s = 0; s < 3; ++s) rec.est[e].alarms[s] = peak[e].peak > opt.threshold_scales[s];
      const double kk = k_first[e];
      rec.est[e].latency_bound_s = kk > 1.0 ? nldo_design::contact_latency_bound(*th[e], kk) : -1;
      rec.est[e].excess_peak_s = k_peak_time[e];
    }
    return rec;
  }
};

// The bounds the thresholds are derived from, along the planned motions (the designer's
// knowledge: the trajectories and the payload's maximum): max |d tau_d,i/dt| of the smooth
// part (model error x torque rate, viscous friction x acceleration, the payload's torque
// rate) and max |payload torque|, by inverse dynamics of the nominal chain along every
// reference of the study, times 1.5 (the tracking error's share; checked by the runs).
template <int N>
void planned_bounds(const ArmSpec<N>& arm, const StudyOptions& o, const nldo_design::Spec& spec, int runs,
                    VectorXd& rate, VectorXd& payload) {
  using V = Vec<double, N>;
  using Chain = model::SerialChain<N, double>;
  Chain nominal(arm.desc);
  const double pm = o.payload_max >= 0 ? o.payload_max : arm.payload_kg;
  Chain loaded(plant_description<N>(arm.desc, 0.0, pm, arm.payload_offset_z));
  typename Chain::Data d0{}, d1{};
  model::DynamicsTerms<double, N> t0{}, t1{};
  rate = VectorXd::Zero(N);
  payload = VectorXd::Zero(N);
  const double dt = 2e-3, eps = o.model_error / (1.0 - o.model_error);
  for (int r = 0; r < runs; ++r) {
    std::mt19937_64 rng(o.seed * 1000003ull + static_cast<std::uint64_t>(r));
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    for (int skip = 0; skip < 3; ++skip) (void)u01(rng);  // payload, friction, model error draws
    const Reference<N> ref = random_reference<N>(spec, rng, 0.0);
    V prev_u = V::Zero(), prev_p = V::Zero(), prev_qd = V::Zero();
    for (double t = 0; t <= ref.end_of_motion(); t += dt) {
      V q, qd, qdd;
      ref.at(t, q, qd, qdd);
      model::compute_terms(nominal, d0, q, qd, t0);
      model::compute_terms(loaded, d1, q, qd, t1);
      const V u = t0.mass * qdd + t0.nonlinear;
      const V p = t1.mass * qdd + t1.nonlinear - u;
      if (t > 0) {
        for (int i = 0; i < N; ++i) {
          const double ud = std::abs(u(i) - prev_u(i)) / dt, pd = std::abs(p(i) - prev_p(i)) / dt;
          const double vd = arm.viscous[i] * std::abs(qd(i) - prev_qd(i)) / dt;
          rate(i) = std::max(rate(i), eps * (ud + pd) + pd + vd);
        }
      }
      for (int i = 0; i < N; ++i) payload(i) = std::max(payload(i), std::abs(p(i)));
      prev_u = u;
      prev_p = p;
      prev_qd = qd;
    }
  }
  rate *= 1.5;
  payload *= 1.2;
}

ThresholdsSummary summarise(const ContactThresholds& t, double gain) {
  ThresholdsSummary s;
  for (int i = 0; i < t.n; ++i) {
    s.static_part.push_back(t.level[0].static_part(i));
    s.velocity_gain.push_back(t.level[0].velocity_gain(i));
    s.model_gain.push_back(t.level[0].model_gain(i));
    s.collision_static.push_back(t.level[1].static_part(i));
  }
  s.rate = t.rate;
  s.rho = t.rho;
  s.arming_time_s = t.arming_time_s;
  s.latency_bound_3x_s = nldo_design::contact_latency_bound(t, 3.0);
  s.gain = gain;
  return s;
}

template <int N>
Result<StudyResult> run_arm(const ArmSpec<N>& arm, const StudyOptions& o) {
  using namespace nldo_design;
  const std::string dir = o.design_dir.empty() ? std::string(NLDO_CONTACT_DESIGN_DIR) : o.design_dir;
  const Result<Robot> robot = load_robot(dir + "/" + arm.robot_file);
  if (!robot) return robot.error();
  Result<Spec> spec = load_spec(dir + "/" + arm.spec_file, robot.value());
  if (!spec) return spec.error();
  if (o.grid_points > 0) spec.value().grid_points = o.grid_points;
  if (o.lmi_grid_points > 0) spec.value().lmi_grid_points = o.lmi_grid_points;
  spec.value().period_s = o.period_s;
  const auto models = make_models(robot.value(), false);
  const Result<Bounds> b = compute_bounds(models, spec.value().q_min, spec.value().q_max, spec.value().qd_max,
                                          spec.value().grid_points);
  if (!b) return b.error();

  ContactSpec cs;
  cs.coulomb = VectorXd(N);
  cs.viscous = VectorXd(N);
  cs.encoder_step = VectorXd(N);
  for (int i = 0; i < N; ++i) {
    cs.coulomb(i) = arm.coulomb[i];
    cs.viscous(i) = arm.viscous[i];
    cs.encoder_step(i) = arm.prismatic_step_um[i] ? 1e-6 : 2.0 * kPi / std::pow(2.0, o.encoder_bits);
  }
  cs.noise_amplitude = VectorXd::Constant(N, o.noise_amplitude);
  cs.model_error = o.model_error;
  if (o.m_samples > 0) cs.m_samples = o.m_samples;
  planned_bounds<N>(arm, o, spec.value(), o.free_runs + o.contact_runs, cs.disturbance_rate, cs.payload_torque);
  // The detection design (contact_thresholds.hpp): Y = y Mbar with its matrix certificate and
  // the momentum observer's K_i, both the least gains within the latency target.
  const Result<DetectionDesign> det = design_matrix_detection(models, spec.value(), b.value(), cs);
  if (!det) return det.error();
  ContactSpec cn = cs, cm = cs;
  cm.momentum_gain = det.value().momentum_gain;
  cn.estimator = ContactEstimator::kNldo;
  cm.estimator = ContactEstimator::kMomentum;
  const Result<ContactThresholds> tn = derive_contact_thresholds(models, spec.value(), b.value(), det.value().design, cn);
  if (!tn) return tn.error();
  const Result<ContactThresholds> tm = derive_contact_thresholds(models, spec.value(), b.value(), det.value().design, cm);
  if (!tm) return tm.error();

  StudyResult r;
  r.arm = N == 6 ? Arm::kPuma : Arm::kScara;
  r.dof = N;
  r.y_compensation = o.y_compensation > 0 ? o.y_compensation : arm.y_compensation;
  r.y_detection = det.value().y;
  r.detection_rate = det.value().rate;
  r.detection_rate_least = det.value().rate_least;
  r.detection_spread = det.value().spread;
  r.detection_spread_scalar = det.value().spread_scalar;
  r.detection_coupling = det.value().certificate.coupling;
  r.detection_q_bar_is_centre = det.value().q_bar_is_centre;
  for (int i = 0; i < N; ++i) {
    r.detection_q_bar.push_back(det.value().q_bar(i));
    for (int j = 0; j < N; ++j) r.detection_y_matrix.push_back(det.value().design.y(i, j));
  }
  r.thresholds[0] = summarise(tn.value(), r.y_detection);
  r.thresholds[1] = summarise(tm.value(), tm.value().momentum_gain(0));
  for (int i = 0; i < N; ++i) {
    r.disturbance_rate.push_back(cs.disturbance_rate(i));
    r.payload_torque.push_back(cs.payload_torque(i));
  }
  // KDL's column (PUMA): the nominal chain with its armature as KDL joint inertia, the momentum
  // observer's thresholds and its gain (KDL takes one gain for every joint: the design's K is
  // the same on every joint: design_matrix_detection's criterion does not depend on the joint).
  int ne = 2;
  double kdl_gain = tm.value().momentum_gain(0);
  r.kdl = "absent: this build has no orocos_kdl";
#if NLDO_CONTACT_HAVE_KDL
  std::unique_ptr<sim::KdlContact> kdl;
  if (!o.kdl) {
    r.kdl = "absent: not requested";
  } else if (N != 6) {
    r.kdl = "absent: the study runs KDL on the PUMA only";
  } else if ((tm.value().momentum_gain.array() - kdl_gain).abs().maxCoeff() != 0.0) {
    r.kdl = "absent: the momentum observer's gains differ per joint, KDL takes one";
  } else {
    kdl = std::make_unique<sim::KdlContact>(arm.desc);
    ne = 3;
    r.kdl = "present";
    r.thresholds[kKdl] = r.thresholds[1];
  }
#endif
  r.estimators = ne;
  const double arming = std::max(tn.value().arming_time_s, tm.value().arming_time_s);
  const int total = o.free_runs + o.contact_runs;
  StudyOptions quiet = o;
  quiet.progress = nullptr;
  for (int k = 0; k < total; ++k) {
    if (o.progress) o.progress(static_cast<double>(k) / total);
    const bool with_contact = k >= o.free_runs;
    const std::uint64_t seed = o.seed * 1000003ull + static_cast<std::uint64_t>(k);
    Rig<N> local(arm, quiet, spec.value(), &tn.value(), &tm.value(), det.value().design.y, arming);
    local.y_comp = r.y_compensation;
    local.ne = ne;
    local.kdl_gain = kdl_gain;
#if NLDO_CONTACT_HAVE_KDL
    local.kdl = kdl.get();
#endif
    local.settle_rate = r.y_compensation / (spec.value().use_margin ? b.value().sigma2.bound : b.value().sigma2.sampled);
    r.runs.push_back(local.run(with_contact ? k - o.free_runs : k, with_contact, seed));
  }
  if (o.progress) o.progress(1.0);
  r.ok = true;
  return r;
}

}  // namespace

Result<StudyResult> run_contact_study(const StudyOptions& o) {
  if (o.free_runs < 0 || o.contact_runs < 0) return ToolError{"--runs: must be >= 0"};
  if (!(o.model_error >= 0.0 && o.model_error < 1.0)) return ToolError{"--model-error: must be in [0, 1)"};
  if (o.substeps < 1) return ToolError{"--substeps: must be >= 1"};
  if (o.arm == Arm::kPuma) {
    static const ArmSpec<6> a = puma_spec();
    return run_arm<6>(a, o);
  }
  static const ArmSpec<4> a = scara_spec();
  return run_arm<4>(a, o);
}

}  // namespace nldo::sim::contact_study
