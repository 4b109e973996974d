#include "nldo_sim/ident/cli.hpp"

#include <cmath>
#include <cstdio>
#include <utility>

#include "nldo_sim/study_io.hpp"

namespace nldo::sim::ident {

const char* cli_usage() {
  return "usage: nldo_identify --log LOG.csv --out ROBOT.json [options]\n"
         "       nldo_identify --simulate LOG.csv [--out ROBOT.json] [simulation options]\n"
         "PHANToM Omni parameter identification of Appendix B (joint 2 locked, coordinates q1, q3):\n"
         "the regressor (B.2) through the filter L(s) = omega/(omega + s) (B.3), no acceleration,\n"
         "recursive least squares; writes the robot file nldo_design reads (robots/phantom.json\n"
         "schema: alpha, alpha_halfwidth = confidence x standard deviation, limits).\n"
         "Log: CSV with header t_s,q1_rad,q3_rad,tau1_nm,tau3_nm (s, rad, N.m), uniform step, one\n"
         "row per sample; tau = torque applied from t_k to t_k+1 (zero-order hold).\n"
         "\n"
         "identification:\n"
         "  --log FILE              the log to identify from\n"
         "  --out FILE              the robot JSON to write\n"
         "  --omega W               filter cut-off omega in rad/s (default 2*pi*8 = 50.27, Appendix B)\n"
         "  --lambda L              RLS forgetting factor in (0, 1] (default 1)\n"
         "  --p0 P                  RLS initial covariance P0 = P*I (default 1e4)\n"
         "  --smoothing-cutoff HZ   zero-phase smoothing of angles and torques (default 4 Hz)\n"
         "  --skip S                seconds ignored at each end (filter start-up; default 0.5)\n"
         "  --min-duration S        shortest usable log (default 10)\n"
         "  --max-condition C       refuse above this condition number (default 1e4)\n"
         "  --confidence K          alpha_halfwidth = K standard deviations (default 3)\n"
         "  --friction-columns      also identify viscous + Coulomb friction per joint\n"
         "simulation (--simulate FILE writes a log; with --out it is then identified):\n"
         "  --duration S            (default 60)\n"
         "  --noise RAD             Gaussian angle noise std (default 0)\n"
         "  --counts N              encoder counts per revolution, 0 = none (default 15000, the Omni's)\n"
         "  --friction              the section 6 study's joint friction in the plant\n"
         "  --seed N                noise seed (default 1)\n"
         "  --substeps N            plant RK4 substeps per 1 ms sample (default 10)\n"
         "  --quiet                 no summary on stdout\n"
         "  --help                  this text\n"
         "Exit status: 0 ok, 2 bad option, 3 bad or too short log, 4 ill-conditioned regressor,\n"
         "5 output not written, 6 simulation failed.\n";
}

Result<CliOptions> parse_cli(int argc, const char* const* argv) {
  CliOptions options;
  options.simulation.counts_per_rev = 15000.0;
  auto fail = [&](const std::string& msg) -> Result<CliOptions> {
    if (options.help) return options;
    return ToolError{msg};
  };
  IdentifyOptions& id = options.identify;
  SimulationOptions& sim = options.simulation;
  for (int i = 1; i < argc; ++i) {
    cli::Option opt = cli::split_option(argv[i]);
    const std::string& arg = opt.name;
    if (arg == "--help" || arg == "-h") {
      options.help = true;
      continue;
    }
    if (arg == "--friction-columns" || arg == "--friction" || arg == "--quiet") {
      if (opt.has_value) return fail("option " + arg + " takes no value");
      if (arg == "--friction-columns") id.friction_columns = true;
      else if (arg == "--friction") sim.friction = true;
      else
        options.quiet = true;
      continue;
    }
    static const char* const kWithValue[] = {"--log", "--out", "--simulate", "--omega", "--lambda", "--p0",
                                             "--smoothing-cutoff", "--skip", "--min-duration", "--max-condition",
                                             "--confidence", "--duration", "--noise", "--counts", "--seed", "--substeps"};
    bool known = false;
    for (const char* k : kWithValue) known = known || arg == k;
    if (!known) return fail("unknown option '" + arg + "' (see --help)");
    if (!cli::take_value(opt, i, argc, argv)) return fail("option " + arg + " needs a value");
    const std::string& v = opt.value;
    double d = 0.0;
    auto number = [&](bool positive) { return cli::parse_double(v, d) && (!positive || d > 0.0); };
    if (arg == "--log" || arg == "--out" || arg == "--simulate") {
      if (v.empty()) return fail(arg + " needs a file name");
      (arg == "--log"   ? options.log_path
       : arg == "--out" ? options.out_path
                        : options.simulate_path) = v;
    } else if (arg == "--omega") {
      if (!number(true)) return fail("--omega must be a number > 0 (rad/s)");
      id.omega_rad_s = d;
    } else if (arg == "--lambda") {
      if (!number(true) || d > 1.0) return fail("--lambda must be in (0, 1]");
      id.lambda = d;
    } else if (arg == "--p0") {
      if (!number(true)) return fail("--p0 must be a number > 0");
      id.initial_covariance = d;
    } else if (arg == "--smoothing-cutoff") {
      if (!number(true)) return fail("--smoothing-cutoff must be a number > 0 (Hz)");
      id.smoothing_cutoff_hz = d;
    } else if (arg == "--skip") {
      if (!cli::parse_double(v, d) || d < 0.0) return fail("--skip must be a number >= 0 (s)");
      id.skip_s = d;
    } else if (arg == "--min-duration") {
      if (!number(true)) return fail("--min-duration must be a number > 0 (s)");
      id.min_duration_s = d;
    } else if (arg == "--max-condition") {
      if (!number(true) || d <= 1.0) return fail("--max-condition must be a number > 1");
      id.max_condition = d;
    } else if (arg == "--confidence") {
      if (!number(true)) return fail("--confidence must be a number > 0");
      id.confidence = d;
    } else if (arg == "--duration") {
      if (!number(true) || d > 3600.0) return fail("--duration must be in (0, 3600] s");
      sim.duration_s = d;
    } else if (arg == "--noise") {
      if (!cli::parse_double(v, d) || d < 0.0) return fail("--noise must be a number >= 0 (rad)");
      sim.noise_rad = d;
    } else if (arg == "--counts") {
      if (!cli::parse_double(v, d) || d < 0.0 || d != std::floor(d)) return fail("--counts must be a non-negative integer");
      sim.counts_per_rev = d;
    } else if (arg == "--seed") {
      if (!cli::parse_double(v, d) || d < 0.0 || d != std::floor(d) || d > 9.0e15) return fail("--seed must be a non-negative integer");
      sim.seed = static_cast<std::uint64_t>(d);
    } else if (arg == "--substeps") {
      if (!cli::parse_double(v, d) || d != std::floor(d) || d < 1 || d > 1000) return fail("--substeps must be an integer in [1, 1000]");
      sim.substeps = static_cast<int>(d);
    }
  }
  if (options.help) return options;
  if (!options.log_path.empty() && !options.simulate_path.empty())
    return fail("give either --log (identify a log) or --simulate (make one), not both");
  if (options.log_path.empty() && options.simulate_path.empty())
    return fail("nothing to do: give --log or --simulate (see --help)");
  if (!options.log_path.empty() && options.out_path.empty())
    return fail("--log needs --out (the robot JSON to write)");
  return options;
}

int run_cli(int argc, const char* const* argv) {
  const Result<CliOptions> p = parse_cli(argc, argv);
  if (!p) {
    std::fprintf(stderr, "nldo_identify: %s\n", p.error().message.c_str());
    return kExitBadOption;
  }
  const CliOptions& o = p.value();
  if (o.help) {
    std::fputs(cli_usage(), stdout);
    return kExitOk;
  }
  Log log;
  std::string source = o.log_path;
  if (!o.simulate_path.empty()) {
    const Result<Simulation> simulated = simulate_log(o.simulation);
    if (!simulated) {
      std::fprintf(stderr, "nldo_identify: simulation failed: %s\n",
                   simulated.error().message.c_str());
      return kExitSimulationFailed;
    }
    const Simulation& s = simulated.value();
    if (const Status written = write_log(o.simulate_path, s.log); !written) {
      std::fprintf(stderr, "nldo_identify: %s\n", written.error().message.c_str());
      return kExitWriteFailed;
    }
    if (!o.quiet)
      std::printf("simulated %zu samples (%.1f s, noise %.3g rad, %.0f counts/rev, friction %s, torque clipped %llu) -> %s\n",
                  s.log.rows.size(), o.simulation.duration_s, o.simulation.noise_rad, o.simulation.counts_per_rev,
                  o.simulation.friction ? "on" : "off", static_cast<unsigned long long>(s.torque_clipped), o.simulate_path.c_str());
    if (o.out_path.empty()) return kExitOk;
    log = s.log;
    source = o.simulate_path + " (simulated)";
  } else {
    Result<Log> read = read_log(o.log_path);
    if (!read) {
      std::fprintf(stderr, "nldo_identify: %s\n", read.error().message.c_str());
      return kExitBadLog;
    }
    log = std::move(read).value();
  }
  const Result<IdentResult, IdentFailure> identified = identify(log, o.identify);
  if (!identified) {
    const IdentFailure& e = identified.error();
    std::fprintf(stderr, "nldo_identify: %s: %s\n", to_string(e.code), e.message.c_str());
    if (e.code == IdentError::kIllConditioned) return kExitIllConditioned;
    return e.code == IdentError::kBadOptions ? kExitBadOption : kExitBadLog;
  }
  const IdentResult& r = identified.value();
  if (const Status written = write_robot_json(o.out_path, r, o.identify, JointLimits{}, source); !written) {
    std::fprintf(stderr, "nldo_identify: %s\n", written.error().message.c_str());
    return kExitWriteFailed;
  }
  if (!o.quiet) {
    const model::PhantomParams c = model::phantom_table5_central(), u = model::phantom_table5_uncertainty();
    std::printf("%ld samples, T = %.6g s, condition number %.4g, residual RMS %.3g / %.3g N.m (kappa %.3g / %.3g)\n",
                r.rows_used, r.period_s, r.condition, r.residual_rms[0], r.residual_rms[1], r.kappa[0], r.kappa[1]);
    std::printf("param   identified (RLS)     +- halfwidth    batch LS             Table 5\n");
    for (int i = 0; i < kAlphaCount; ++i)
      std::printf("alpha%d  % .6e  %.3e   % .6e   % .3e +- %.2e\n", i + 1, r.alpha[i], r.alpha_halfwidth[i],
                  r.alpha_batch[i], c.alpha[i], u.alpha[i]);
    if (r.has_friction)
      std::printf("friction: viscous1 %.3e, Coulomb1 %.3e, viscous3 %.3e, Coulomb3 %.3e\n", r.friction[0], r.friction[1],
                  r.friction[2], r.friction[3]);
    std::printf("wrote %s\n", o.out_path.c_str());
  }
  return kExitOk;
}

}  // namespace nldo::sim::ident
