// M^(q) + N^(q, qd) of the 6-DOF PUMA 560: nldo::model::SerialChain (double, float) against
// Orocos KDL's ChainDynParam (JntToMass + JntToCoriolis + JntToGravity), same description,
// same configurations, one run. Also the parts separately and full inverse dynamics (RNEA vs
// KDL's ChainIdSolver_RNE).
#include <benchmark/benchmark.h>

#include <kdl/chaindynparam.hpp>
#include <kdl/chainidsolver_recursive_newton_euler.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/jntspaceinertiamatrix.hpp>
#include <random>

#include "kdl_chain.hpp"
#include "nldo/model/puma560.hpp"
#include "nldo/model/serial_chain.hpp"

namespace {

constexpr int kN = 6;
constexpr int kSamples = 64;  // cycled through, so no result can be hoisted out of the loop

struct Samples {
  nldo::Vec<double, kN> q[kSamples], qd[kSamples], qdd[kSamples];
  Samples() {
    const auto desc = nldo::model::puma560_description();
    std::mt19937 rng(42);
    for (int s = 0; s < kSamples; ++s)
      for (int i = 0; i < kN; ++i) {
        const auto& l = desc.links[i];
        q[s](i) = std::uniform_real_distribution<double>(l.position_min, l.position_max)(rng);
        qd[s](i) = std::uniform_real_distribution<double>(-l.velocity_max, l.velocity_max)(rng);
        qdd[s](i) = std::uniform_real_distribution<double>(-5.0, 5.0)(rng);
      }
  }
};

const Samples& samples() {
  static const Samples s;
  return s;
}

template <class Scalar>
struct OurPuma {
  using Chain = nldo::model::SerialChain<kN, Scalar>;
  Chain chain{nldo::model::puma560_description()};
  typename Chain::Data data{};
  typename Chain::Vector q[kSamples], qd[kSamples], qdd[kSamples];
  OurPuma() {
    for (int s = 0; s < kSamples; ++s) {
      q[s] = samples().q[s].template cast<Scalar>();
      qd[s] = samples().qd[s].template cast<Scalar>();
      qdd[s] = samples().qdd[s].template cast<Scalar>();
    }
  }
};

template <class Scalar>
void BM_Ours_MassAndNonlinear(benchmark::State& state) {
  OurPuma<Scalar> p;
  typename OurPuma<Scalar>::Chain::Matrix M;
  typename OurPuma<Scalar>::Chain::Vector n;
  int s = 0;
  for (auto _ : state) {
    p.chain.update_configuration(p.data, p.q[s]);
    p.chain.mass_matrix(p.data, M);
    p.chain.nonlinear_effects(p.data, p.qd[s], n);
    benchmark::DoNotOptimize(M.data());
    benchmark::DoNotOptimize(n.data());
    benchmark::ClobberMemory();
    s = (s + 1) % kSamples;
  }
}
BENCHMARK(BM_Ours_MassAndNonlinear<double>)->Name("PUMA560/M+N/nldo_double");
BENCHMARK(BM_Ours_MassAndNonlinear<float>)->Name("PUMA560/M+N/nldo_float");

struct KdlPuma {
  KDL::Chain chain;
  KDL::ChainDynParam dyn;
  KDL::ChainIdSolver_RNE rne;
  KDL::JntArray q[kSamples], qd[kSamples], qdd[kSamples];
  KDL::JntArray coriolis{kN}, gravity{kN}, tau{kN};
  KDL::JntSpaceInertiaMatrix M{kN};
  KDL::Wrenches wrenches;
  static KDL::Chain make() {
    const auto d = nldo::model::puma560_description();
    return nldo::test::make_kdl_chain(d.links, kN);
  }
  KdlPuma()
      : chain(make()),
        dyn(chain, KDL::Vector(0.0, 0.0, -9.81)),
        rne(chain, KDL::Vector(0.0, 0.0, -9.81)),
        wrenches(chain.getNrOfSegments(), KDL::Wrench::Zero()) {
    for (int s = 0; s < kSamples; ++s) {
      q[s].resize(kN);
      qd[s].resize(kN);
      qdd[s].resize(kN);
      for (int i = 0; i < kN; ++i) {
        q[s](i) = samples().q[s](i);
        qd[s](i) = samples().qd[s](i);
        qdd[s](i) = samples().qdd[s](i);
      }
    }
  }
};

void BM_Kdl_MassAndNonlinear(benchmark::State& state) {
  KdlPuma k;
  int s = 0;
  for (auto _ : state) {
    k.dyn.JntToMass(k.q[s], k.M);
    k.dyn.JntToCoriolis(k.q[s], k.qd[s], k.coriolis);
    k.dyn.JntToGravity(k.q[s], k.gravity);
    benchmark::DoNotOptimize(k.M.data.data());
    benchmark::DoNotOptimize(k.coriolis.data.data());
    benchmark::DoNotOptimize(k.gravity.data.data());
    benchmark::ClobberMemory();
    s = (s + 1) % kSamples;
  }
}
BENCHMARK(BM_Kdl_MassAndNonlinear)->Name("PUMA560/M+N/kdl_ChainDynParam");

// --- the parts ---

template <class Scalar>
void BM_Ours_Mass(benchmark::State& state) {
  OurPuma<Scalar> p;
  typename OurPuma<Scalar>::Chain::Matrix M;
  int s = 0;
  for (auto _ : state) {
    p.chain.update_configuration(p.data, p.q[s]);
    p.chain.mass_matrix(p.data, M);
    benchmark::DoNotOptimize(M.data());
    benchmark::ClobberMemory();
    s = (s + 1) % kSamples;
  }
}
BENCHMARK(BM_Ours_Mass<double>)->Name("PUMA560/M/nldo_double");

void BM_Kdl_Mass(benchmark::State& state) {
  KdlPuma k;
  int s = 0;
  for (auto _ : state) {
    k.dyn.JntToMass(k.q[s], k.M);
    benchmark::DoNotOptimize(k.M.data.data());
    benchmark::ClobberMemory();
    s = (s + 1) % kSamples;
  }
}
BENCHMARK(BM_Kdl_Mass)->Name("PUMA560/M/kdl_JntToMass");

template <class Scalar>
void BM_Ours_InverseDynamics(benchmark::State& state) {
  OurPuma<Scalar> p;
  typename OurPuma<Scalar>::Chain::Vector tau;
  int s = 0;
  for (auto _ : state) {
    p.chain.update_configuration(p.data, p.q[s]);
    p.chain.inverse_dynamics(p.data, p.qd[s], p.qdd[s], tau);
    benchmark::DoNotOptimize(tau.data());
    benchmark::ClobberMemory();
    s = (s + 1) % kSamples;
  }
}
BENCHMARK(BM_Ours_InverseDynamics<double>)->Name("PUMA560/RNEA/nldo_double");

void BM_Kdl_InverseDynamics(benchmark::State& state) {
  KdlPuma k;
  int s = 0;
  for (auto _ : state) {
    k.rne.CartToJnt(k.q[s], k.qd[s], k.qdd[s], k.wrenches, k.tau);
    benchmark::DoNotOptimize(k.tau.data.data());
    benchmark::ClobberMemory();
    s = (s + 1) % kSamples;
  }
}
BENCHMARK(BM_Kdl_InverseDynamics)->Name("PUMA560/RNEA/kdl_ChainIdSolver_RNE");

}  // namespace
