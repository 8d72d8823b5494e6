// Unit tests of the portable firmware logic beyond the shared vectors: parser corners, limits,
// ramps, the command watchdog and the POS reply.
#include <gtest/gtest.h>

#include <string>

#include "controller.h"

namespace {

using telearm::ChannelLimits;
using telearm::Controller;
using telearm::Ramp;
using telearm::config::ChannelConfig;

struct Rig {
  std::string out;
  Controller ctl{&Rig::write, this};
  static void write(void* ctx, const char* s, uint8_t n) { static_cast<Rig*>(ctx)->out.append(s, n); }
  // Send bytes at time now_ms; returns and clears what the controller wrote.
  std::string send(const std::string& bytes, uint32_t now_ms = 0) {
    for (char c : bytes)
      if (ctl.feed(static_cast<uint8_t>(c), now_ms)) ctl.recompute();
    std::string r = out;
    out.clear();
    return r;
  }
  // One servo frame went out.
  void frame() { ctl.advance(); }
};

TEST(Parser, CrOnlyRightBeforeLf) {
  Rig r;
  EXPECT_EQ(r.send("<1,90.0,60>\r\n"), "OK 1\n");
  EXPECT_EQ(r.send("<1,90.0,60>\r \n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0\r,60>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("\r\n"), "");
}

TEST(Parser, ResultsDoNotLeakIntoTheNextLine) {
  Rig r;
  EXPECT_EQ(r.send("<1,90.0,60>\n\n  \r\n"), "OK 1\n");
  EXPECT_EQ(r.send("<1,900.0,60>\n\n"), "ERR RANGE\n");
  EXPECT_EQ(r.send("<1,9\n\n \n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<V>\n\n"), "VER telearm-fw 1 8\n");
}

TEST(Parser, LineLengthBoundary) {
  Rig r;
  std::string frame = "<1,90.0,60>";
  std::string ok = frame + std::string(255 - frame.size(), ' ');
  ASSERT_EQ(ok.size(), 255u);
  EXPECT_EQ(r.send(ok + "\n"), "OK 1\n");
  EXPECT_EQ(r.send(ok + " \n"), "ERR LENGTH\n");
  // an earlier error wins over the length
  EXPECT_EQ(r.send("x" + std::string(400, ' ') + "\n"), "ERR SYNTAX\n");
  // a long line answers once, and the next line is fine
  EXPECT_EQ(r.send(std::string(1000, ' ') + "\n<V>\n"), "ERR LENGTH\nVER telearm-fw 1 8\n");
}

TEST(Parser, FullAtSeventeenthFrameStart) {
  Rig r;
  std::string line;
  for (int i = 0; i < 16; ++i) line += "<2,10.0,0>";
  EXPECT_EQ(r.send(line + "<1,200.0,0>\n"), "ERR FULL\n");
  EXPECT_EQ(r.send(line + " \n"), "OK 16\n");
}

TEST(Parser, GrammarCorners) {
  Rig r;
  EXPECT_EQ(r.send("<01,0,0>\n"), "OK 1\n");          // 1*2DIGIT allows a leading zero
  EXPECT_EQ(r.send("<1,000.0,0000>\n"), "OK 1\n");    // 3 + 1 digits, 4 speed digits
  EXPECT_EQ(r.send("<1,180.0,1000>\n"), "OK 1\n");
  EXPECT_EQ(r.send("<1,180.1,0>\n"), "ERR RANGE\n");
  EXPECT_EQ(r.send("<1,999.9,0>\n"), "ERR RANGE\n");
  EXPECT_EQ(r.send("<100,1,0>\n"), "ERR SYNTAX\n");   // three id digits
  EXPECT_EQ(r.send("<1,90.,0>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,.5,0>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,10000>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,+1>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,60*2>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,60*200>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,60*G0>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<1,90.0,60> >\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("\t<1,90.0,60>\t<2,1.0,5> \n"), "OK 2\n");
  EXPECT_EQ(r.send("<0,1.0,5>\n"), "ERR ID\n");
  EXPECT_EQ(r.send("<9,1.0,5>\n"), "ERR ID\n");
  EXPECT_EQ(r.send("<v>\n"), "ERR SYNTAX\n");
}

TEST(Parser, DetachAndWatchdogForms) {
  Rig r;
  EXPECT_EQ(r.send("<X,>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<X,9>\n"), "ERR ID\n");
  EXPECT_EQ(r.send("<X,123>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<X*58>\n"), "OK 1\n");  // 'X' = 0x58
  EXPECT_EQ(r.send("<W>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<W,>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<W,600000>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<W,60000>\n"), "OK 0\n");
  EXPECT_EQ(r.ctl.watchdog().timeout_ms(), 60000);
  EXPECT_EQ(r.send("<W,0><1,5.0,0><X,1>\n"), "OK 2\n");
  EXPECT_FALSE(r.ctl.attached(0));
  EXPECT_EQ(r.ctl.ramp(0).target, 5000u);
}

TEST(Parser, StatusAndVersionAlone) {
  Rig r;
  EXPECT_EQ(r.send("<V> \n"), "VER telearm-fw 1 8\n");
  EXPECT_EQ(r.send("<1,1.0,0><V>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<V><V>\n"), "ERR SYNTAX\n");
  EXPECT_EQ(r.send("<?*3F>\n").substr(0, 4), "POS ");
  EXPECT_EQ(r.send("<?*3E>\n"), "ERR CHECKSUM\n");
}

TEST(Parser, FirstErrorInByteOrder) {
  Rig r;
  EXPECT_EQ(r.send("<1,90.0,60*21><42,1,1>\n"), "ERR CHECKSUM\n");
  EXPECT_EQ(r.send("<1,90.0,1001*00>\n"), "ERR RANGE\n");  // speed is checked at '*'
  EXPECT_EQ(r.send("<1,9<\n"), "ERR SYNTAX\n");
}

TEST(Pos, ReportsCurrentTargetState) {
  Rig r;
  EXPECT_EQ(r.send("<?>\n"),
            "POS 1:90.0:90.0:D 2:90.0:90.0:D 3:90.0:90.0:D 4:90.0:90.0:D 5:90.0:90.0:D 6:90.0:90.0:D "
            "7:90.0:90.0:D 8:90.0:90.0:D\n");
  EXPECT_EQ(r.send("<2,100.0,10><8,0.5,0>\n"), "OK 2\n");
  r.frame();  // 2: 90.0 -> 90.2, 8 jumps
  r.frame();  // 2: 90.4
  EXPECT_EQ(r.send("<?>\n"),
            "POS 1:90.0:90.0:D 2:90.4:100.0:A 3:90.0:90.0:D 4:90.0:90.0:D 5:90.0:90.0:D 6:90.0:90.0:D "
            "7:90.0:90.0:D 8:0.5:0.5:A\n");
}

TEST(Limits, DefaultMapIsExactToHalfMicrosecond) {
  ChannelLimits l(telearm::config::kChannelTable[0]);
  EXPECT_EQ(l.pulse_ticks(0), 1000);
  EXPECT_EQ(l.pulse_ticks(90000), 3000);
  EXPECT_EQ(l.pulse_ticks(180000), 5000);
  for (uint32_t t = 0; t <= 1800; ++t) {
    double want_us = 500.0 + t / 10.0 * 2000.0 / 180.0;
    double got_us = l.pulse_ticks(t * 100) / 2.0;
    ASSERT_LE(std::abs(got_us - want_us), 0.25 + 1e-9) << t;
  }
}

TEST(Limits, HardLimitsClampTargetsAndPulses) {
  ChannelConfig c{1, 'D', 2, 500, 2500, 1000, 2000, 900};
  ChannelLimits l(c);
  EXPECT_EQ(l.lo_mdeg(), 45000u);   // 1000 us
  EXPECT_EQ(l.hi_mdeg(), 135000u);  // 2000 us
  EXPECT_EQ(l.clamp_mdeg(0), 45000u);
  EXPECT_EQ(l.clamp_mdeg(180000), 135000u);
  EXPECT_EQ(l.pulse_ticks(0), 2000);
  EXPECT_EQ(l.pulse_ticks(180000), 4000);
  // a reversed servo
  ChannelConfig rc{1, 'D', 2, 2400, 600, 700, 2500, 900};
  ChannelLimits rl(rc);
  EXPECT_EQ(rl.pulse_ticks(0), 4800);
  EXPECT_EQ(rl.pulse_ticks(180000), 1400);  // 600 us, clamped up to 700 us
  EXPECT_EQ(rl.hi_mdeg(), 170000u);         // 700 us
  EXPECT_EQ(rl.lo_mdeg(), 0u);
  EXPECT_EQ(rl.pulse_ticks(rl.hi_mdeg()), 1400);
}

TEST(Limits, ClampTenthsEqualsClampMdegOfTheTenthsForEveryTenthAndLimit) {
  // The 16-bit clamp the controller applies a move with, against the millidegree one, for every tenth on
  // a grid of maps (forward, reversed, narrow, flat) and hard limits that config.h admits, ~1.5e7 cases.
  uint32_t checked = 0;
  const uint16_t ends[][2] = {{500, 2500}, {2500, 500}, {1000, 2000}, {2400, 600}, {1500, 1500}, {900, 3300},
                              {5000, 2500}, {0, 2500}, {1234, 1237}, {3100, 4000}};
  for (const auto& e : ends) {
    for (uint16_t lo = 200; lo <= 2500; lo = static_cast<uint16_t>(lo + 37)) {
      for (uint16_t hi = lo; hi <= 2500; hi = static_cast<uint16_t>(hi + 41)) {
        ChannelLimits l(ChannelConfig{1, 'D', 2, e[0], e[1], lo, hi, 900});
        for (uint16_t t = 0; t <= 1800; ++t) {
          ASSERT_EQ(l.clamp_tenths(t), l.clamp_mdeg(t * 100u))
              << e[0] << ".." << e[1] << " us, limits " << lo << ".." << hi << ", tenths " << t;
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 1000000u);
}

TEST(Ramp, NinetyDegreesAtNinetyPerSecondIsFiftyFrames) {
  Ramp r;
  r.base = r.next = 0;
  r.target = 90000;
  r.speed = 90;
  r.recompute();
  int frames = 0;
  while (r.base != r.target) {
    r.advance();
    ++frames;
    ASSERT_LT(frames, 1000);
  }
  EXPECT_EQ(frames, 50);  // 50 x 20 ms = 1.000 s
}

TEST(Ramp, SpeedZeroJumpsInNextFrame) {
  Ramp r;
  r.base = r.next = 10000;
  r.target = 170000;
  r.speed = 0;
  r.recompute();
  EXPECT_EQ(r.next, 170000u);
  r.advance();
  EXPECT_EQ(r.base, 170000u);
}

TEST(Ramp, NoOvershootDownward) {
  Ramp r;
  r.base = r.next = 100000;
  r.target = 99999;
  r.speed = 1000;
  r.recompute();
  EXPECT_EQ(r.next, 99999u);
}

TEST(Controller, BatchStartsInSameFrameAndRampsFromRest) {
  Rig r;
  r.send("<1,0.0,90><2,180.0,90><3,90.0,0>\n");
  EXPECT_EQ(r.ctl.ramp(0).next, 90000u - 1800u);
  EXPECT_EQ(r.ctl.ramp(1).next, 90000u + 1800u);
  EXPECT_EQ(r.ctl.ramp(2).next, 90000u);
  for (int i = 0; i < 50; ++i) r.frame();
  EXPECT_EQ(r.ctl.ramp(0).base, 0u);
  EXPECT_EQ(r.ctl.ramp(1).base, 180000u);
  EXPECT_EQ(r.ctl.next_pulse_ticks(0), 1000);
  EXPECT_EQ(r.ctl.next_pulse_ticks(1), 5000);
}

TEST(Controller, DetachedChannelDoesNotRamp) {
  Rig r;
  r.send("<1,0.0,90>\n");
  r.frame();
  r.send("<X,1>\n");
  uint32_t at = r.ctl.ramp(0).base;
  for (int i = 0; i < 10; ++i) r.frame();
  EXPECT_EQ(r.ctl.ramp(0).base, at);
  EXPECT_FALSE(r.ctl.attached(0));
  r.send("<1,0.0,90>\n");  // a move re-attaches and ramps on from there
  EXPECT_TRUE(r.ctl.attached(0));
  EXPECT_EQ(r.ctl.ramp(0).next, at - 1800u);
}

TEST(Watchdog, FiresOnceAfterMillisAndMoveRearms) {
  Rig r;
  EXPECT_EQ(r.send("<W,500>\n", 1000), "OK 0\n");
  EXPECT_FALSE(r.ctl.poll(1499));
  EXPECT_TRUE(r.ctl.poll(1500));
  EXPECT_EQ(r.out, "EVT TIMEOUT\n");
  r.out.clear();
  EXPECT_FALSE(r.ctl.poll(5000));  // once
  // a failed line, a status and a detach do not re-arm it
  r.send("<1,200.0,0>\n<?>\n<X>\n", 5000);
  EXPECT_FALSE(r.ctl.poll(9000));
  EXPECT_EQ(r.send("<1,10.0,0>\n", 9000), "OK 1\n");
  EXPECT_FALSE(r.ctl.poll(9499));
  EXPECT_TRUE(r.ctl.poll(9500));
  EXPECT_EQ(r.send("<W,0>\n", 9600), "EVT TIMEOUT\nOK 0\n");
  r.send("<1,10.0,0>\n", 9600);
  EXPECT_FALSE(r.ctl.poll(100000));
}

TEST(Watchdog, ClockWraps) {
  Rig r;
  r.send("<W,100>\n", 0xFFFFFFF0u);
  EXPECT_FALSE(r.ctl.poll(0x10u));
  EXPECT_TRUE(r.ctl.poll(0x54u));
}

TEST(Watchdog, TimeoutActionAsConfigured) {
  Rig r;
  r.send("<W,100><1,0.0,10>\n", 0);
  r.frame();
  r.frame();
  ASSERT_TRUE(r.ctl.poll(100));
  r.ctl.recompute();
  if (telearm::config::kTimeoutAction == telearm::config::TimeoutAction::Detach) {
    for (uint8_t ch = 0; ch < Controller::channels(); ++ch) EXPECT_FALSE(r.ctl.attached(ch));
  } else {
    EXPECT_TRUE(r.ctl.attached(0));
    EXPECT_EQ(r.ctl.ramp(0).base, 90000u - 400u);
    EXPECT_EQ(r.ctl.ramp(0).target, 90000u - 600u);  // holds at the frame about to go out
    EXPECT_EQ(r.ctl.ramp(0).next, 90000u - 600u);
    for (int i = 0; i < 5; ++i) r.frame();
    EXPECT_EQ(r.ctl.ramp(0).base, 90000u - 600u);
  }
}

}  // namespace
