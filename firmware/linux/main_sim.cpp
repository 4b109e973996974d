// nldo_joint_controller, simulation backend: the SCARA of section 5 (host_sim's stick-slip
// plant behind SimBackend) run in real time by the Linux application, following the
// pick-and-place reference (65). The whole backend-specific part is this file; a SocketCAN or
// Omni main builds its backend from the config's backend section and makes the same call.
#include <cstdio>

#include "nldo_fw/linux/app_config.hpp"
#include "nldo_fw/linux/cli_options.hpp"
#include "nldo_fw/linux/joint_controller_app.hpp"
#include "nldo_sim/scara_study.hpp"  // sim::ScaraPlant
#include "nldo_hal/sim_backend.hpp"
#include "nldo_sim/pick_and_place.hpp"

int main(int argc, char** argv) {
  namespace app = nldo::fw::linux_app;
  app::CliOptions cli;
  if (const app::CliStatus s = app::parse_cli(argc, argv, cli); !s.ok) {
    std::fprintf(stderr, "nldo_joint_controller: %s\n%s", s.error.c_str(), app::cli_usage());
    return app::kExitUsage;
  }
  if (cli.help) {
    std::fputs(app::cli_usage(), stdout);
    return app::kExitOk;
  }
  app::AppConfig config;
  if (const app::ConfigStatus s = app::load_app_config(cli.config_path, "sim", config); !s.ok) {
    std::fprintf(stderr, "nldo_joint_controller: %s\n", s.error.c_str());
    return app::kExitConfig;
  }

  using V4 = nldo::Vec<double, 4>;
  const nldo::model::Scara<double> model;  // Table 2: plant and controller model are the same
  const nldo::sim::FrictionModel<4> friction =
      config.sim.friction ? nldo::sim::scara_friction_table2() : nldo::sim::FrictionModel<4>{};
  nldo::sim::ScaraPlant plant(model, friction, config.sim.payload_n, config.sim.substeps);
  nldo::hal::SimBackendConfig bc;
  bc.period_s = static_cast<double>(config.period_us) * 1e-6;
  bc.homed = config.sim.homed;
  nldo::hal::SimBackend<nldo::sim::ScaraPlant, double> backend(plant, bc);

  const V4 theta_final = (V4() << nldo::sim::kStudyPi / 5, nldo::sim::kStudyPi / 8, 0.01, nldo::sim::kStudyPi / 6).finished();
  const double dt = bc.period_s, trajectory_s = config.sim.trajectory_s;
  // Cycle k samples the plant at t = k dt (SimBackend's clock), so the reference uses k too.
  const auto reference = [&](std::uint64_t k) {
    return nldo::sim::pick_and_place<4>(theta_final, trajectory_s, static_cast<double>(k) * dt);
  };
  return app::run_joint_controller(config, cli, backend, model, reference, "sim");
}
