// The application's build-time selection (model, scalar, backend, loop) and the two hot entry
// points. They live in control_step.cpp, apart from the configuration (in double), printing
// and startup of app.cpp, so that the 1 kHz path can be given its own flags
// (NLDO_FW_HOT_PATH_FLAGS). By default the whole image is -Os with Eigen's kernels and the Q
// operators forced inline (inline_policy.hpp): -O2 on the hot path alone takes 24 % fewer
// instructions but 2.3 KiB more flash, over the 24 KiB budget (SCARA Q16.16 on the M3:
// docs/firmware.md).
#pragma once

#include <cstdint>

#include "nldo/fixed.hpp"
#include "nldo/nldo.hpp"
#include "nldo_fw/control_loop.hpp"
#include "recorded_input.hpp"
#include "replay_backend.hpp"

#if defined(NLDO_FW_APP_PUMA_FLOAT) || defined(NLDO_FW_APP_PUMA_Q20)
#define NLDO_FW_PUMA 1
#include "nldo/model/puma560.hpp"
#include "nldo/model/serial_chain.hpp"
#endif

namespace nldo::fw::app {

#if defined(NLDO_FW_APP_SCARA_Q16)
using Scalar = nldo::fixed::Q<16>;
using Model = nldo::model::Scara<Scalar>;
inline constexpr int kDof = 4;
inline constexpr const char* kName = "scara_q16";
#elif defined(NLDO_FW_APP_SCARA_FLOAT)
using Scalar = float;
using Model = nldo::model::Scara<Scalar>;
inline constexpr int kDof = 4;
inline constexpr const char* kName = "scara_float";
#elif defined(NLDO_FW_APP_PUMA_FLOAT)
using Scalar = float;
using Model = nldo::model::SerialChain<6, Scalar>;
inline constexpr int kDof = 6;
inline constexpr const char* kName = "puma560_float";
#elif defined(NLDO_FW_APP_PUMA_Q20)
// F = 20: analysis::choose_chain_frac_bits(puma560_with_drives_description(), 2.0, 3)
// (docs/fixed-point.md: no operation of the chain can saturate in the position/velocity box).
using Scalar = nldo::fixed::Q<20>;
using Model = nldo::model::SerialChain<6, Scalar>;
inline constexpr int kDof = 6;
inline constexpr const char* kName = "puma560_q20";
#else
#error "define one of NLDO_FW_APP_SCARA_Q16, NLDO_FW_APP_SCARA_FLOAT, NLDO_FW_APP_PUMA_FLOAT, NLDO_FW_APP_PUMA_Q20"
#endif

using Vector = nldo::Vec<Scalar, kDof>;
using Controller = nldo::control::JointController<Model>;
using Backend = nldo::fw::ReplayBackend<Scalar, kDof>;
inline constexpr std::size_t kTelemetryRecords = 16;  // drained every cycle by main()
// The collision detector (in the image's scalar) supervises every cycle: events only
// (ReactionKind::kNone), so the torque is the unsupervised loop's, bit for bit.
using Supervisor = nldo::fw::DetectorSupervisor<Model>;
using Detector = nldo::contact::CollisionDetector<Scalar, kDof>;
using Loop = nldo::fw::ControlLoop<Backend, Controller, kTelemetryRecords, Supervisor>;
using Reference = nldo::control::Reference<Scalar, kDof>;

// Defined in app.cpp (static storage: their RAM is .bss, counted by arm-none-eabi-size).
extern Controller g_controller;
extern Supervisor g_supervisor;
extern Detector g_detector;  // the same detector stepped on its own (the report's count)
extern Loop g_loop;

// control_step.cpp: one ControlLoop cycle, and one JointController step on its own.
nldo::fw::CycleResult<Scalar, kDof> cycle(const Reference& ref);
nldo::control::StepOutput<Scalar, kDof> step(const Vector& q, const Vector& qd, const Reference& ref);
nldo::contact::DetectorStep<Scalar, kDof> detect(std::uint32_t sample, const Vector& tau_hat, const Vector& qd,
                                                 const Vector& torque);

}  // namespace nldo::fw::app
