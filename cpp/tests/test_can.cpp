// ctest: the MIT codec, the bus over a socketpair, the simulated motors, and every safety
// behaviour of the motor group made to trip.
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "cartpush/can/can_bus.hpp"
#include "cartpush/can/mit_protocol.hpp"
#include "cartpush/can/motor_group.hpp"
#include "cartpush/can/sim_motor.hpp"
#include "check.hpp"

using namespace cartpush::can;

namespace {

void test_codec_round_trip() {
  const MotorRange r;
  MitCommand c{1.234, -3.5, 42.0, 1.1, -7.25};
  can_frame f;
  const EncodeResult e = encode_command(7, c, r, f);
  CHECK(e.ok && e.saturated == 0 && f.can_id == 7 && f.len == 8);
  MitCommand d;
  CHECK(decode_command(f, r, d) == DecodeStatus::kOk);
  CHECK_NEAR(d.p, c.p, 25.0 / 65535 / 2 + 1e-12);  // half a quantum
  CHECK_NEAR(d.v, c.v, 100.0 / 4095 / 2 + 1e-12);
  CHECK_NEAR(d.kp, c.kp, 500.0 / 4095 / 2 + 1e-12);
  CHECK_NEAR(d.kd, c.kd, 5.0 / 4095 / 2 + 1e-12);
  CHECK_NEAR(d.tau, c.tau, 36.0 / 4095 / 2 + 1e-12);
  // the extremes map to all-zero and all-one bits
  CHECK(float_to_uint(-12.5, -12.5, 12.5, 16) == 0 && float_to_uint(12.5, -12.5, 12.5, 16) == 0xFFFF);
  CHECK_NEAR(uint_to_float(0xFFF, -18, 18, 12), 18.0, 1e-12);
}

void test_codec_known_frame() {
  // p = 0, v = 0, kp = 0, kd = 0, tau = 0 in the symmetric ranges: mid-scale codes
  can_frame f;
  encode_command(1, MitCommand{}, MotorRange{}, f);
  const uint8_t expect[8] = {0x80, 0x00, 0x80, 0x00, 0x00, 0x00, 0x08, 0x00};
  CHECK(std::memcmp(f.data, expect, 8) == 0);
  encode_special(3, Special::kEnterMotorMode, f);
  const uint8_t enter[8] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC};
  CHECK(std::memcmp(f.data, enter, 8) == 0 && f.can_id == 3);
  Special s;
  CHECK(is_special(f, s) && s == Special::kEnterMotorMode);
}

void test_codec_saturates_and_refuses() {
  can_frame f;
  std::memset(&f, 0xAB, sizeof f);
  const can_frame before = f;
  EncodeResult e = encode_command(1, MitCommand{0, 0, 0, 0, NAN}, MotorRange{}, f);
  CHECK(!e.ok && std::memcmp(&f, &before, sizeof f) == 0);  // refused, frame untouched
  e = encode_command(1, MitCommand{20.0, 0, 600.0, 0, -30.0}, MotorRange{}, f);
  CHECK(e.ok && e.saturated == (kSatP | kSatKp | kSatTau));
  MitCommand d;
  decode_command(f, MotorRange{}, d);
  CHECK_NEAR(d.p, 12.5, 1e-12);
  CHECK_NEAR(d.tau, -18.0, 1e-12);
}

void test_reply_forms() {
  const MotorRange r;
  MitReply m;
  m.id = 5, m.p = -0.5, m.v = 2.0, m.tau = 3.0, m.temperature_c = 41, m.error = 9;
  can_frame f;
  encode_reply(m, r, false, f);
  MitReply d;
  CHECK(decode_reply(f, r, d) == DecodeStatus::kOk && f.len == 6 && !d.extended && d.id == 5);
  CHECK_NEAR(d.p, -0.5, 4e-4);
  encode_reply(m, r, true, f);
  CHECK(decode_reply(f, r, d) == DecodeStatus::kOk && d.extended && d.temperature_c == 41 && d.error == 9);
  f.len = 3;
  CHECK(decode_reply(f, r, d) == DecodeStatus::kBadLength);
}

struct Rig {
  int fds[2];
  CanBus* host;
  SimulatedMotorBus* sim;
  MotorGroup* group;
  explicit Rig(bool threaded = true) {
    CHECK(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds) == 0);
    host = new CanBus(fds[0], true);
    std::vector<SimulatedMotor> motors(6);
    GroupConfig cfg;
    for (int i = 0; i < 6; ++i) {
      motors[i].id = static_cast<uint8_t>(i + 1);
      MotorConfig mc;
      mc.name = "m" + std::to_string(i + 1);
      mc.id = motors[i].id;
      mc.torque_limit = i % 3 == 2 ? 9.0 : 18.0;
      cfg.motors.push_back(mc);
    }
    cfg.reply_timeout_us = 200000;  // generous: these tests are about logic, not timing (a loaded CI box stalls)
    sim = new SimulatedMotorBus(fds[1], motors);
    if (threaded) sim->start();
    group = new MotorGroup(*host, cfg);
  }
  ~Rig() {
    delete group;
    delete sim;
    delete host;
  }
  bool up(double t = 0.0) { return group->configure() && group->activate(t); }
};

std::vector<MitCommand> hold(double kp, double p = 0.0, double tau = 0.0) {
  return std::vector<MitCommand>(6, MitCommand{p, 0.0, kp, 1.0, tau});
}

void test_closed_loop_reaches_a_position() {
  Rig rig;
  CHECK(rig.up());
  double t = 0.0;
  for (int k = 0; k < 1500; ++k, t += 0.002) {  // 3 s at 500 Hz
    rig.group->set_commands(hold(20.0, 0.5), t);
    const CycleReport r = rig.group->cycle(t);
    if (r.received != 6) std::printf("cycle %d: received %d missed %d unexpected %d corrupt %d\n", k, r.received, r.missed, r.unexpected, r.corrupt);
    CHECK(r.received == 6 && r.missed == 0);
  }
  for (const MotorState& s : rig.group->states()) CHECK_NEAR(s.p, 0.5, 2e-3);
  CHECK(rig.group->deactivate() && rig.group->lifecycle() == Lifecycle::kInactive);
}

void test_commands_refused_unless_active() {
  Rig rig;
  CHECK(!rig.group->set_commands(hold(1.0), 0.0));  // unconfigured
  CHECK(rig.group->configure());
  CHECK(!rig.group->set_commands(hold(1.0), 0.0));  // inactive
  CHECK(rig.group->activate(0.0));
  CHECK(rig.group->set_commands(hold(1.0), 0.0));
  std::vector<MitCommand> bad = hold(1.0);
  bad[4].tau = NAN;
  CHECK(!rig.group->set_commands(bad, 0.001));  // non-finite: refused at the door
  CHECK(rig.group->refused_commands() == 3);
  CHECK(rig.group->deactivate());
  CHECK(!rig.group->set_commands(hold(1.0), 0.1));
}

void test_limits_are_applied_last() {
  Rig rig;
  CHECK(rig.up());
  std::vector<MitCommand> c = hold(0.0, 0.0, 100.0);  // far beyond every torque limit
  c[0].v = 40.0;
  rig.group->set_commands(c, 0.0);
  const CycleReport r = rig.group->cycle(0.0);
  CHECK(r.saturated & kSatTau && r.saturated & kSatV);
  for (int i = 0; i < 6; ++i) CHECK_NEAR(rig.group->states()[i].tau, i % 3 == 2 ? 9.0 : 18.0, 0.01);
}

void test_watchdog_damps_then_zero_torque_latched() {
  Rig rig;
  CHECK(rig.up());
  rig.group->set_commands(hold(0.0, 0.0, 3.0), 0.0);  // spin the motors up
  double t = 0.0;
  for (; t < 0.04; t += 0.002) rig.group->cycle(t);
  CHECK(!rig.group->watchdog_tripped());
  CycleReport r;
  double v_before = 0.0;
  for (; t < 0.06; t += 0.002) {  // no fresh command for > 50 ms
    v_before = rig.group->states()[0].v;
    r = rig.group->cycle(t);
  }
  CHECK(rig.group->watchdog_tripped() && r.stop == StopMode::kDamping);
  // damping only: the motor's torque is -kd v (v as it entered the step), bounded by kd |v|
  const auto& s = rig.group->states()[0];
  CHECK(std::abs(v_before) > 0.5);  // it was moving
  CHECK_NEAR(s.tau, -rig.group->config().damping_kd * v_before, 0.03);
  for (; t < 0.7; t += 0.002) r = rig.group->cycle(t);
  CHECK(r.stop == StopMode::kZeroTorque);
  for (const MotorState& m : rig.group->states()) CHECK_NEAR(m.tau, 0.0, 0.01);
  rig.group->set_commands(hold(0.0, 0.0, 3.0), t);  // a fresh command does not clear it
  r = rig.group->cycle(t);
  CHECK(r.stop == StopMode::kZeroTorque && r.watchdog);
  rig.group->reset_watchdog();
  rig.group->set_commands(hold(0.0, 0.0, 3.0), t);
  r = rig.group->cycle(t);
  CHECK(r.stop == StopMode::kNone);
}

void test_estop_latches() {
  Rig rig;
  CHECK(rig.up());
  rig.group->set_commands(hold(10.0, 0.3), 0.0);
  rig.group->cycle(0.0);
  rig.group->estop(0.002);
  double t = 0.002;
  CycleReport r;
  for (; t < 1.0; t += 0.002) {
    rig.group->set_commands(hold(10.0, 0.3), t);  // fresh commands keep coming
    r = rig.group->cycle(t);
  }
  CHECK(r.estop && r.stop == StopMode::kZeroTorque);
  rig.group->reset_estop();
  r = rig.group->cycle(t);
  CHECK(!r.estop && r.stop == StopMode::kNone);
}

void test_motor_fault_latched_and_second_error_finalizes() {
  Rig rig(false);
  rig.sim->start();
  CHECK(rig.up());
  rig.sim->stop();
  rig.sim->motors()[3].fault = Fault::kErrorCode;
  rig.sim->motors()[3].error_code = 7;
  rig.sim->start();
  rig.group->set_commands(hold(1.0), 0.0);
  rig.group->cycle(0.0);
  CHECK(rig.group->lifecycle() == Lifecycle::kError);
  CHECK(rig.group->states()[3].fault == 7);
  CHECK(rig.group->last_error() == "motor 'm4' fault code 7");
  CHECK(!rig.group->set_commands(hold(1.0), 0.01));
  CHECK(rig.group->recover() && rig.group->lifecycle() == Lifecycle::kInactive);
  CHECK(rig.group->states()[3].fault == 0);
  // the motor still reports the fault: activating again is the second error
  CHECK(!rig.group->activate(0.02));
  CHECK(rig.group->lifecycle() == Lifecycle::kFinalized);
  CHECK(!rig.group->recover() && !rig.group->configure());
}

void test_lost_replies_become_a_timeout_fault() {
  Rig rig(false);
  rig.sim->start();
  CHECK(rig.up());
  rig.sim->stop();
  rig.sim->motors()[1].fault = Fault::kNoReply;
  rig.sim->start();
  double t = 0.0;
  CycleReport r;
  for (int k = 0; k < 2; ++k, t += 0.002) {
    rig.group->set_commands(hold(1.0), t);
    r = rig.group->cycle(t);
    CHECK(r.missed == 1 && rig.group->lifecycle() == Lifecycle::kActive);
  }
  rig.group->set_commands(hold(1.0), t);
  rig.group->cycle(t);  // the third in a row
  CHECK(rig.group->lifecycle() == Lifecycle::kError && rig.group->states()[1].fault == kFaultReplyTimeout);
}

void test_wrong_id_corrupt_and_late_replies_are_not_taken() {
  for (Fault fault : {Fault::kWrongId, Fault::kCorruptFrame, Fault::kLateReply}) {
    Rig rig(false);
    rig.sim->start();
    CHECK(rig.up());
    rig.sim->stop();
    rig.sim->motors()[0].fault = fault;
    rig.sim->motors()[0].late_us = 400000;  // beyond the 200 ms reply timeout
    rig.sim->start();
    rig.group->set_commands(hold(1.0), 0.0);
    const CycleReport r = rig.group->cycle(0.0);
    if (r.missed != 1 || r.received != 5) std::printf("fault %d: received %d missed %d\n", int(fault), r.received, r.missed);
    CHECK(r.missed == 1 && r.received == 5);
    if (fault == Fault::kWrongId) CHECK(r.unexpected == 1);
    if (fault == Fault::kCorruptFrame) CHECK(r.corrupt == 1);
  }
}

void test_config_validated() {
  auto problem = [](auto edit) {
    GroupConfig cfg;
    for (int i = 0; i < 6; ++i) {
      MotorConfig m;
      m.name = "m" + std::to_string(i + 1);
      m.id = static_cast<uint8_t>(i + 1);
      cfg.motors.push_back(m);
    }
    edit(cfg);
    return cfg.validate();
  };
  CHECK(problem([](GroupConfig&) {}).empty());
  CHECK(problem([](GroupConfig& c) { c.motors[2].id = 1; }) == "motor 'm3': id 1 is used twice");
  CHECK(problem([](GroupConfig& c) { c.motors[0].torque_limit = 25.0; }) ==
        "motor 'm1': torque_limit must be positive and within the motor's torque range");
  CHECK(problem([](GroupConfig& c) { c.motors[5].range.kd_max = -1.0; }) == "motor 'm6': motor ranges need min < max");
  CHECK(problem([](GroupConfig& c) { c.watchdog_timeout_s = 0.0; }) == "watchdog_timeout_s must be positive");
  int fds[2];
  socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds);
  CanBus bus(fds[0], true);
  bool threw = false;
  try {
    MotorGroup g(bus, GroupConfig{});
  } catch (const std::invalid_argument& e) {
    threw = std::string(e.what()) == "no motors configured";
  }
  CHECK(threw);
  ::close(fds[1]);
}

}  // namespace

int main() {
  test_codec_round_trip();
  test_codec_known_frame();
  test_codec_saturates_and_refuses();
  test_reply_forms();
  test_closed_loop_reaches_a_position();
  test_commands_refused_unless_active();
  test_limits_are_applied_last();
  test_watchdog_damps_then_zero_torque_latched();
  test_estop_latches();
  test_motor_fault_latched_and_second_error_finalizes();
  test_lost_replies_become_a_timeout_fault();
  test_wrong_id_corrupt_and_late_replies_are_not_taken();
  test_config_validated();
  return cartpush::test::finish("test_can");
}
