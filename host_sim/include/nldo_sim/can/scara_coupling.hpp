// The plant behind the emulated drives: joint i of a plant is driven by drive i's applied
// torque, and drive i reports joint i's position and velocity. The plant has the interface of
// the simulation backend's plants (nldo_hal/sim_backend.hpp): kDof, state().q / .qd, and
// advance(torque, period_s) under a zero-order-hold torque. ScaraStudyPlant is the SCARA of
// the section 5 study (StickSlipPlant with the Table 2 friction (63) and the 2 N payload (64)).
//
// Time stepping (PlantCoupling is the emulator's once-per-SYNC-period hook, see
// DriveEmulator::poll): at the first SYNC of each period, BEFORE the drives act on it, the
// plant advances over the elapsed period under the torque the drives applied during it, then
// every drive's actual values are set from the plant state (the TPDOs answering this SYNC
// report it). How long the elapsed period is:
//   kSync  one nominal period per SYNC (simulated-time runs: in-process, or a vcan run that is
//          to reproduce the in-process run; the plant then does not see SYNC jitter);
//   kHost  the time between this SYNC and the previous one on the poll() clock (real-time runs
//          against a real controller: a late SYNC means the arm moved longer under the old
//          torque, as a real one would). Integrated in steps of at most one nominal period.
// Brakes: while any drive is not in operation enabled, the arm is held by its brakes: the
// plant does not advance and its velocity is set to zero (an ideal holding brake). So the arm
// stays at rest through the master's start-up and enable handshake, whatever its length, and
// stops when a drive faults.
#pragma once

#include <cstdint>

#include "nldo/core/types.hpp"
#include "nldo/model/scara.hpp"
#include "nldo_hal/sim/friction.hpp"
#include "nldo_hal/sim/payload.hpp"

namespace nldo::sim::can {

enum class PlantClock : std::uint8_t { kSync, kHost };

// The study's SCARA plant behind the SimBackend plant interface: the same substeps and
// payload torque as the SCARA study's plant (nldo_hal/sim/scara_plant.hpp).
struct ScaraStudyPlant {
  static constexpr int kDof = 4;
  using Plant = StickSlipPlant<model::Scara<double>>;
  using Vector = Vec<double, 4>;

  // Compiled once, in the drive emulator's library (can_emulator/scara_study_plant.cpp).
  ScaraStudyPlant(const model::Scara<double>& m, const FrictionModel<4>& f, double payload_n, int substeps_per_period);

  const Plant::State& state() const { return plant.state(); }
  void advance(const Vector& tau, double period_s);
  void hold();  // brakes: at rest where it is

  const model::Scara<double>& model;
  Plant plant;
  Vector wrench;
  int substeps;
};

template <class Plant>
class PlantCoupling {
 public:
  static constexpr int kDof = Plant::kDof;
  using Vector = Vec<double, kDof>;

  struct Stats {
    std::uint64_t periods = 0;        // hook calls (SYNC periods)
    std::uint64_t advanced = 0;       // periods the plant moved
    std::uint64_t braked = 0;         // periods held by the brakes
    std::uint64_t long_gaps = 0;      // kHost: elapsed > 2 nominal periods (late SYNC)
    double simulated_s = 0.0;         // plant time advanced
  };

  PlantCoupling(Plant& plant, double period_s, PlantClock clock = PlantClock::kSync)
      : plant_(plant), period_s_(period_s), clock_(clock) {}

  // The emulator's per-period hook.
  template <class Emulator>
  void operator()(Emulator& emu) {
    static_assert(Emulator::kDrives == kDof, "one drive per plant joint");
    ++stats_.periods;
    double elapsed_s = period_s_;
    if (clock_ == PlantClock::kHost) {
      elapsed_s = have_last_ ? static_cast<double>(emu.now_us() - last_us_) * 1e-6 : 0.0;
      if (elapsed_s > 2.0 * period_s_) ++stats_.long_gaps;
    }
    have_last_ = true;
    last_us_ = emu.now_us();
    if (emu.all_operation_enabled()) {
      Vector tau;
      for (int i = 0; i < kDof; ++i) tau(i) = emu.applied_torque(i);
      while (elapsed_s > 0.0) {
        const double h = elapsed_s < period_s_ ? elapsed_s : period_s_;
        plant_.advance(tau, h);
        elapsed_s -= h;
        stats_.simulated_s += h;
      }
      last_torque_ = tau;
      ++stats_.advanced;
    } else {
      plant_.hold();
      last_torque_.setZero();
      ++stats_.braked;
    }
    publish(emu);
  }

  // Sets every drive's actual values from the plant (also before the first SYNC).
  template <class Emulator>
  void publish(Emulator& emu) const {
    const Vector q = plant_.state().q, qd = plant_.state().qd;
    for (int i = 0; i < kDof; ++i) emu.set_actual(i, q(i), qd(i));
  }

  const Stats& stats() const { return stats_; }
  const Vector& last_torque() const { return last_torque_; }  // applied over the last period

 private:
  Plant& plant_;
  double period_s_;
  PlantClock clock_;
  bool have_last_ = false;
  std::uint64_t last_us_ = 0;
  Vector last_torque_ = Vector::Zero();
  Stats stats_{};
};

}  // namespace nldo::sim::can
