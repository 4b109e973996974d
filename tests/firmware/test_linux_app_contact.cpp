// The Linux application's contact part (firmware/linux, docs/contact.md "Reactions"): the
// "contact" section of the configuration (every error names the field), the detector
// configuration built from it, and the summary's event lines, fed through the real telemetry
// writer from a ControlLoop whose supervisor sees a pushed SCARA.
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "nldo_fw/control_loop.hpp"
#include "nldo_fw/linux/app_config.hpp"
#include "nldo_fw/linux/joint_controller_app.hpp"
#include "nldo_fw/linux/telemetry_writer.hpp"
#include "nldo_hal/sim/pick_and_place.hpp"
#include "nldo_hal/sim/scara_plant.hpp"
#include "nldo_hal/sim_backend.hpp"

namespace nldo::test {
namespace {

namespace app = fw::linux_app;
using V4 = Vec<double, 4>;

const char* kWithContact = R"({
  "period_us": 1000,
  "realtime": {"priority": 70},
  "controller": {"kp": [2, 2, 2, 2], "kv": [1.5, 1.5, 1.5, 1.5], "observer": {"y": 95.8}},
  "telemetry": {"path": "t.csv"},
  "contact": {"contact_nm": [5, 5, 5, 5], "collision_nm": [10, 10, 10, 10],
              "velocity_gain": [0.5, 0.5, 0, 0], "debounce_samples": 2, "reaction": "stop1",
              "stop_time_s": 0.05},
  "backend": {"sim": {}}
})";

std::string with(const std::string& from, const std::string& to) {
  std::string s = kWithContact;
  const std::size_t at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

TEST(LinuxAppContact, TheSectionIsParsedIntoTheDetectorConfiguration) {
  app::AppConfig c;
  const app::ConfigStatus s = app::parse_app_config(kWithContact, "sim", c);
  ASSERT_TRUE(s.ok) << s.error;
  ASSERT_TRUE(app::check_joint_count(c, 4).ok);
  EXPECT_TRUE(c.contact.enabled);
  EXPECT_EQ(c.contact.reaction, app::ContactReaction::kStop1);
  EXPECT_EQ(c.contact.debounce_samples, 2);
  EXPECT_EQ(c.contact.release_samples, 10);  // the default
  const auto d = app::detector_config<4>(c.contact);
  EXPECT_EQ(d.level[0].static_part(2), 5.0);
  EXPECT_EQ(d.level[1].static_part(3), 10.0);
  EXPECT_EQ(d.level[1].velocity_gain(1), 0.5);
  EXPECT_EQ(d.level[0].model_gain(0), 0.0);
  EXPECT_EQ(d.debounce_samples, 2);
  contact::CollisionDetector<double, 4> detector;
  EXPECT_TRUE(detector.configure(d).ok());
  EXPECT_EQ(app::reaction_kind(c.contact.reaction), fw::ReactionKind::kStop1);
  // Without the section: no detector.
  app::AppConfig plain;
  ASSERT_TRUE(app::parse_app_config(
                  with(R"("contact": {"contact_nm": [5, 5, 5, 5], "collision_nm": [10, 10, 10, 10],
              "velocity_gain": [0.5, 0.5, 0, 0], "debounce_samples": 2, "reaction": "stop1",
              "stop_time_s": 0.05},)",
                       ""),
                  "sim", plain)
                  .ok);
  EXPECT_FALSE(plain.contact.enabled);
}

TEST(LinuxAppContact, EveryErrorNamesTheField) {
  struct Case {
    std::string from, to, expected;
    bool at_joint_check;
  };
  const Case cases[] = {
      {R"("reaction": "stop1")", R"("reaction": "stop2")", "contact.reaction: expected", false},
      {R"("debounce_samples": 2)", R"("debounce_samples": 0)", "contact.debounce_samples", false},
      {R"("stop_time_s": 0.05)", R"("stop_time_s": 0)", "contact.stop_time_s", false},
      {R"("stop_time_s": 0.05)", R"("stop_time": 0.05)", "contact.stop_time: unknown field", false},
      {R"("contact_nm": [5, 5, 5, 5])", R"("contact_nm": [5, 5, 0, 5])", "contact.contact_nm[2]",
       false},
      {R"("contact_nm": [5, 5, 5, 5], )", "", "contact.contact_nm: missing", false},
      {R"("collision_nm": [10, 10, 10, 10])", R"("collision_nm": [10, 10, 10])",
       "contact.collision_nm: expected 4 values", true},
      {R"("collision_nm": [10, 10, 10, 10])", R"("collision_nm": [10, 4, 10, 10])",
       "contact.collision_nm[1]: must be >= contact.contact_nm[1]", true},
  };
  for (const Case& k : cases) {
    app::AppConfig c;
    app::ConfigStatus s = app::parse_app_config(with(k.from, k.to), "sim", c);
    if (k.at_joint_check) {
      ASSERT_TRUE(s.ok) << k.expected << ": " << s.error;
      s = app::check_joint_count(c, 4);
    }
    EXPECT_FALSE(s.ok) << k.expected;
    EXPECT_NE(s.error.find(k.expected), std::string::npos) << "got: " << s.error;
  }
}

// The study plant with an external joint torque.
struct PushedScara {
  static constexpr int kDof = 4;
  explicit PushedScara(const model::Scara<double>& m)
      : inner(m, sim::scara_friction_table2(), 2.0, 10) {}
  const auto& state() const { return inner.state(); }
  void advance(const V4& tau, double period_s) { inner.advance(tau + external, period_s); }
  sim::ScaraPlant inner;
  V4 external = V4::Zero();
};

std::string read_all(std::FILE* f) {
  std::rewind(f);
  std::string s;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) s.append(buf, n);
  return s;
}

// A loop with the application's supervisor type, pushed on joint 2 (index 1) from cycle 500 to
// 800: the detector's onsets and releases go through the telemetry ring and the writer into the
// summary, one line each, with the record's time and the event's fields.
TEST(LinuxAppContact, TheSummaryListsEveryEventWithItsTimeAndFields) {
  using Ctl = control::JointController<model::Scara<double>>;
  using Sup = fw::DetectorSupervisor<model::Scara<double>>;
  using Backend = hal::SimBackend<PushedScara>;
  using Loop = fw::ControlLoop<Backend, Ctl, 4096, Sup>;
  const model::Scara<double> model;
  PushedScara plant(model);
  Backend backend(plant, {});
  Ctl ctl(model);
  Sup sup(model);
  app::AppConfig c;
  ASSERT_TRUE(
      app::parse_app_config(with(R"("reaction": "stop1")", R"("reaction": "none")"), "sim", c).ok);
  ASSERT_TRUE(sup.configure(app::detector_config<4>(c.contact)).ok());
  auto loop = std::make_unique<Loop>(backend, ctl, &sup);
  Ctl::Config cc;
  cc.gains.kp = V4::Constant(2.0);
  cc.gains.kv = V4::Constant(1.5);
  cc.observer.y = observer::scalar_gain<4>(95.8);
  cc.observer.period_s = 1e-3;
  ASSERT_EQ(loop->configure(Loop::Config{}, cc), fw::LoopError::kNone);
  ASSERT_EQ(loop->request_enable(), fw::LoopError::kNone);
  const std::string csv = ::testing::TempDir() + "contact_summary.csv";
  app::TelemetryWriter<Loop::Ring, Loop::Record, 4> writer(loop->telemetry());
  ASSERT_TRUE(writer.open(csv));
  writer.start();
  for (int k = 0; k < 1500; ++k) {
    plant.external.setZero();
    if (k >= 500 && k < 800) plant.external(1) = 30.0;
    const auto r =
        loop->cycle(sim::pick_and_place<4>(sim::scara_pick_and_place_target(), 10.0, k * 1e-3));
    ASSERT_EQ(r.state, fw::LoopState::kRunning);
  }
  writer.stop();
  std::remove(csv.c_str());
  const auto& rc = loop->reaction_counters();
  ASSERT_GE(rc.events, 2u);  // at least an onset and a release on joint 2
  EXPECT_EQ(writer.events().size(), rc.events);
  EXPECT_EQ(writer.events_not_logged(), 0u);
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  app::print_contact_summary(f, writer.events(), writer.events_not_logged(), rc, "none");
  const std::string text = read_all(f);
  std::fclose(f);
  std::printf("%s", text.c_str());
  EXPECT_NE(text.find("contact_reaction none\n"), std::string::npos);
  EXPECT_NE(text.find("contact_events " + std::to_string(rc.events) +
                      " collision_onsets=" + std::to_string(rc.collision_onsets) +
                      " reactions=0 listed=" + std::to_string(rc.events) + " not_listed=0\n"),
            std::string::npos);
  // One line per event, each with the record's time and the event's fields, in order.
  std::size_t at = 0, lines = 0;
  bool active[8] = {};
  for (const auto& le : writer.events()) {
    char line[256];
    std::snprintf(line, sizeof line,
                  "contact_event time_us=%llu cycle=%llu %s level=%s joint=%d estimator=nldo "
                  "isolated_link=%d value=%.6g threshold=%.6g\n",
                  static_cast<unsigned long long>(le.time_us),
                  static_cast<unsigned long long>(le.cycle),
                  le.event.kind == contact::EventKind::kOnset ? "onset" : "release",
                  contact::to_string(le.event.level), le.event.joint, le.event.isolated_link,
                  le.event.value, le.event.threshold);
    const std::size_t found = text.find(line, at);
    EXPECT_NE(found, std::string::npos) << line;
    if (found != std::string::npos) at = found + 1;
    ++lines;
    // The record's time is the backend clock of that cycle (1 ms per cycle from 0).
    EXPECT_EQ(le.time_us, le.cycle * 1000u);
    // Onsets above the threshold, not before the push; a release below release_ratio x the
    // threshold, only of a channel (joint, level) that had an onset.
    const int channel = le.event.joint * 2 + static_cast<int>(le.event.level);
    ASSERT_GE(channel, 0);
    if (le.event.kind == contact::EventKind::kOnset) {
      EXPECT_GT(le.event.value, le.event.threshold);
      EXPECT_GE(le.cycle, 500u);
      EXPECT_FALSE(active[channel]);
      active[channel] = true;
    } else {
      EXPECT_LT(le.event.value, c.contact.release_ratio * le.event.threshold);
      EXPECT_TRUE(active[channel]);
      active[channel] = false;
    }
  }
  EXPECT_EQ(lines, rc.events);
}

}  // namespace
}  // namespace nldo::test
