// ctest: the MIT codec, the bus over a socketpair, the simulated motors, and every safety
// behaviour of the motor group made to trip.
#include <dlfcn.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "cartpush/can/can_bus.hpp"
#include "cartpush/can/mit_protocol.hpp"
#include "cartpush/can/motor_group.hpp"
#include "cartpush/can/mounting.hpp"
#include "cartpush/can/sim_motor.hpp"
#include "check.hpp"

using namespace cartpush::can;

// A full interface queue on demand: while enobufs_fd is set, send() and sendmmsg() on that
// descriptor fail with ENOBUFS as SocketCAN's do when the device's queue is full (this kernel
// has no AF_CAN to fill one). Interposed over the C library's for the whole test binary.
static std::atomic<int> enobufs_fd{-1};
extern "C" ssize_t send(int fd, const void* buf, size_t len, int flags) {
  using send_fn = ssize_t (*)(int, const void*, size_t, int);
  static const send_fn real_send = reinterpret_cast<send_fn>(dlsym(RTLD_NEXT, "send"));
  if (fd == enobufs_fd.load()) {
    errno = ENOBUFS;
    return -1;
  }
  return real_send(fd, buf, len, flags);
}
// Another reader of the same descriptor winning the race: while stolen_fd is set, recv() on it
// takes the frame the poll announced and reports that nothing was there.
static std::atomic<int> stolen_fd{-1};
extern "C" ssize_t recv(int fd, void* buf, size_t len, int flags) {
  using recv_fn = ssize_t (*)(int, void*, size_t, int);
  static const recv_fn real_recv = reinterpret_cast<recv_fn>(dlsym(RTLD_NEXT, "recv"));
  if (fd == stolen_fd.load()) {
    real_recv(fd, buf, len, flags);
    errno = EAGAIN;
    return -1;
  }
  return real_recv(fd, buf, len, flags);
}
extern "C" int sendmmsg(int fd, struct mmsghdr* msgs, unsigned int n, int flags) {
  using sendmmsg_fn = int (*)(int, struct mmsghdr*, unsigned int, int);
  static const sendmmsg_fn real_sendmmsg = reinterpret_cast<sendmmsg_fn>(dlsym(RTLD_NEXT, "sendmmsg"));
  if (fd == enobufs_fd.load()) {
    errno = ENOBUFS;
    return -1;
  }
  return real_sendmmsg(fd, msgs, n, flags);
}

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
  CHECK_NEAR(d.p, 12.5 - 25.0 / 65535, 1e-12);  // the top code is 0xFFFE: never a special frame
  CHECK_NEAR(d.tau, -18.0, 1e-12);
}

void test_no_command_is_a_special_frame() {
  // Every field at (or beyond) the top of its range, tau over its top codes: the frame must
  // never read as enter / exit motor mode or set zero.
  const MotorRange r;
  can_frame f;
  Special s;
  for (int k = 0; k <= 40; ++k) {
    const double tau = r.t_max - k * (r.t_max - r.t_min) / 4095.0 / 2.0 + 1.0;  // from beyond the top down
    CHECK(encode_command(1, MitCommand{r.p_max, r.v_max, r.kp_max, r.kd_max, tau}, r, f).ok);
    CHECK(!is_special(f, s));
  }
  encode_command(1, MitCommand{1e9, 1e9, 1e9, 1e9, 1e9}, r, f);
  const uint8_t top[8] = {0xFF, 0xFE, 0xFF, 0xEF, 0xFE, 0xFF, 0xEF, 0xFE};  // every field at 2^n - 2
  CHECK(std::memcmp(f.data, top, 8) == 0);
}

// Reply bytes written out by hand from the layouts (an encoder independent of ours):
// p = 0 -> 0x8000, v = 0 -> 0x800, tau = 0 -> 0x800 in the symmetric default ranges.
void test_reply_layouts() {
  const MotorRange r;
  MitReply d;
  can_frame f{};
  f.can_id = 0;
  const uint8_t six[8] = {5, 0x80, 0x00, 0x80, 0x08, 0x00};
  std::memcpy(f.data, six, 8);
  f.len = 6;
  CHECK(decode_reply(f, r, d) == DecodeStatus::kOk && d.length == 6 && d.id == 5 && d.error == 0);
  CHECK_NEAR(d.p, 0.0, 25.0 / 65535);
  CHECK_NEAR(d.v, 0.0, 100.0 / 4095);
  CHECK_NEAR(d.tau, 0.0, 36.0 / 4095);
  f.len = 7, f.data[6] = 0xC8;  // + supply voltage code
  CHECK(decode_reply(f, r, d) == DecodeStatus::kOk && d.length == 7 && d.voltage_code == 0xC8 && d.error == 0);
  f.len = 8, f.data[6] = 41, f.data[7] = 9;  // + temperature, error code
  CHECK(decode_reply(f, r, d) == DecodeStatus::kOk && d.length == 8 && d.temperature_c == 41 && d.error == 9);
  for (int len : {0, 3, 5}) {
    f.len = static_cast<uint8_t>(len);
    CHECK(decode_reply(f, r, d) == DecodeStatus::kBadLength);
  }
  // our encoder writes the same layouts, to the master id
  MitReply m;
  m.id = 5, m.p = -0.5, m.v = 2.0, m.tau = 3.0, m.temperature_c = 41, m.error = 9, m.voltage_code = 0xC8;
  for (int len : {6, 7, 8}) {
    encode_reply(m, r, len, 0x10, f);
    CHECK(f.len == len && f.can_id == 0x10 && decode_reply(f, r, d) == DecodeStatus::kOk && d.id == 5);
    CHECK_NEAR(d.p, -0.5, 25.0 / 65535 / 2 + 1e-12);
    CHECK_NEAR(d.tau, 3.0, 36.0 / 4095 / 2 + 1e-12);
  }
}

struct Rig {
  int fds[2];
  CanBus* host;
  SimulatedMotorBus* sim;
  MotorGroup* group;
  explicit Rig(bool threaded = true, void (*edit)(GroupConfig&, std::vector<SimulatedMotor>&) = nullptr) {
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
    if (edit) edit(cfg, motors);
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

// In cycle the motors answer on the host's thread between its send and its read: every reply
// is there at a 1 us reply timeout, which no thread hand-off meets; an injected late reply
// still comes late (the bus's thread sends it when due), three of them latch the timeout
// fault, and the fault's exit-motor-mode frames are answered too (the motors leave motor mode).
void test_in_cycle_motors_answer_within_the_hosts_cycle() {
  Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>&) { c.reply_timeout_us = 1; });
  rig.sim->set_in_cycle(true);
  rig.group->set_after_send([&rig] { rig.sim->serve_pending(); });
  CHECK(rig.up());
  double t = 0.0;
  for (int k = 0; k < 200; ++k, t += 0.002) {
    rig.group->set_commands(hold(20.0, 0.5), t);
    const CycleReport r = rig.group->cycle(t);
    CHECK(r.received == 6 && r.missed == 0);
  }
  for (const MotorState& s : rig.group->states()) CHECK(std::abs(s.p) > 0.05);  // moving towards 0.5
  rig.sim->edit([](std::vector<SimulatedMotor>& m) { m[2].fault = Fault::kLateReply, m[2].late_us = 50000; });
  for (int k = 0; k < 3; ++k, t += 0.002) {
    rig.group->set_commands(hold(20.0, 0.5), t);
    const CycleReport r = rig.group->cycle(t);
    CHECK(r.missed == 1 && r.received == 5);
    std::this_thread::sleep_for(std::chrono::milliseconds(60));  // the late reply comes meanwhile
  }
  CHECK(rig.group->lifecycle() == Lifecycle::kError && rig.group->states()[2].fault == kFaultReplyTimeout);
  CHECK(rig.group->states()[2].late >= 2);  // seen, late, at the start of the next cycles
  const bool any_enabled = rig.sim->edit([](std::vector<SimulatedMotor>& m) {
    bool e = false;
    for (const SimulatedMotor& mo : m) e = e || mo.enabled;
    return e;
  });
  CHECK(!any_enabled);
}

// The host closes its end of the bus (the robot process exits; ros-sim's motors stay): the
// motors' thread ends instead of polling a closed socket, which returns at once, in a loop,
// at a real-time priority above every host thread on the machine.
void test_the_motors_thread_ends_when_the_host_closes_the_bus() {
  Rig rig;
  CHECK(rig.up());
  CHECK(rig.sim->serving() && !rig.host->peer_closed());
  delete rig.group;
  delete rig.host;
  rig.group = nullptr, rig.host = nullptr;
  for (int k = 0; k < 500 && rig.sim->serving(); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  CHECK(!rig.sim->serving());
  rig.sim->stop();  // joins the ended thread
}

// What validate() says of six default motors m1..m6 after `edit`.
template <class Edit>
std::string config_problem(Edit edit) {
  GroupConfig cfg;
  for (int i = 0; i < 6; ++i) {
    MotorConfig m;
    m.name = "m" + std::to_string(i + 1);
    m.id = static_cast<uint8_t>(i + 1);
    cfg.motors.push_back(m);
  }
  edit(cfg);
  return cfg.validate();
}

void test_config_validated() {
  const auto problem = [](auto edit) { return config_problem(edit); };
  CHECK(problem([](GroupConfig&) {}).empty());
  CHECK(problem([](GroupConfig& c) { c.motors[2].id = 1; }) == "motor 'm3': id 1 is used twice");
  CHECK(problem([](GroupConfig& c) { c.motors[0].torque_limit = 25.0; }) ==
        "motor 'm1': torque_limit must be positive and at most the firmware's torque range (18.000 N m), got 25.000");
  CHECK(problem([](GroupConfig& c) { c.motors[5].range.kd_max = -1.0; }) == "motor 'm6': kd_min must be below kd_max");
  CHECK(problem([](GroupConfig& c) { c.watchdog_timeout_s = 0.0; }) == "watchdog_timeout_s must be in (0, 10] s");
  CHECK(problem([](GroupConfig& c) { c.master_id = 3; }) == "master_id 3 is also a motor's id");
  CHECK(problem([](GroupConfig& c) { c.activation_attempts = 0; }) == "activation_attempts must be in 1..100");
  CHECK(problem([](GroupConfig& c) { c.reply_timeout_us = 5000000; }) == "reply_timeout_us must be in 1..1000000");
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

// Limits raised to the ranges' tops: the motors must stay in motor mode (the top codes once
// made the exit-motor-mode frame).
void test_group_at_the_range_tops_keeps_motor_mode() {
  Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>&) {
    for (MotorConfig& m : c.motors) {
      m.torque_limit = m.range.t_max, m.velocity_limit = m.range.v_max;
      m.p_min = m.range.p_min, m.p_max = m.range.p_max;
    }
  });
  CHECK(rig.up());
  const MotorRange r;
  rig.group->set_commands(std::vector<MitCommand>(6, MitCommand{r.p_max, r.v_max, r.kp_max, r.kd_max, r.t_max}), 0.0);
  rig.group->cycle(0.0);
  rig.sim->stop();
  rig.sim->serve_pending();
  Special s;
  for (const SimulatedMotor& m : rig.sim->motors()) CHECK(m.enabled && !is_special(m.last_frame, s));
}

// A reply after the timeout is a missed reply, however regularly it comes: the group
// latches the reply-timeout fault after max_missed_replies cycles and the motors' last
// frame is exit-motor-mode.
void test_late_replies_latch() {
  // (40 ms: a margin of 20 ms on either side of the late reply for a loaded machine)
  Rig rig(false, [](GroupConfig& c, std::vector<SimulatedMotor>&) { c.reply_timeout_us = 40000; });
  rig.sim->start();
  CHECK(rig.up());
  rig.sim->stop();
  rig.sim->motors()[2].fault = Fault::kLateReply;
  rig.sim->motors()[2].late_us = 60000;  // 1.5x the timeout
  rig.sim->start();
  double t = 0.0;
  int cycles = 0, late = 0;
  while (rig.group->lifecycle() == Lifecycle::kActive && cycles < 10) {
    rig.group->set_commands(hold(1.0), t);
    const CycleReport r = rig.group->cycle(t);
    late += r.late;
    if (rig.group->lifecycle() == Lifecycle::kActive) CHECK(r.missed == 1 && r.received == 5);
    ++cycles, t += 0.002;
  }
  CHECK(cycles == rig.group->config().max_missed_replies);
  CHECK(late >= 1);
  CHECK(rig.group->lifecycle() == Lifecycle::kError && rig.group->states()[2].fault == kFaultReplyTimeout);
  CHECK(rig.group->last_error() == "motor 'm3' fault code 129");
  rig.sim->stop();
  rig.sim->serve_pending();  // frames still queued to the motors
  Special s;
  for (const SimulatedMotor& m : rig.sim->motors()) CHECK(is_special(m.last_frame, s) && s == Special::kExitMotorMode);
}

// A host thread descheduled past the reply deadline (a loaded machine) while the replies were
// already in the kernel's queue: they are taken, not counted missed, and nothing latches.
// A motor that really did not answer in that time is still a missed reply.
void test_replies_queued_before_a_late_look_are_taken() {
  Rig rig(false, [](GroupConfig& c, std::vector<SimulatedMotor>&) {
    c.reply_timeout_us = 1500;  // the shipped configuration's
  });
  rig.group->set_after_send([&rig] {
    rig.sim->serve_pending();  // every motor answers at once...
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // ...and the host looks 20 ms later
  });
  CHECK(rig.up());
  double t = 0.0;
  for (int k = 0; k < 5; ++k, t += 0.002) {
    rig.group->set_commands(hold(1.0), t);
    const CycleReport r = rig.group->cycle(t);
    CHECK(r.received == 6 && r.missed == 0);
  }
  CHECK(rig.group->lifecycle() == Lifecycle::kActive);
  rig.sim->motors()[4].fault = Fault::kNoReply;  // silent: no frame ever queued
  int cycles = 0;
  while (rig.group->lifecycle() == Lifecycle::kActive && cycles < 10) {
    rig.group->set_commands(hold(1.0), t);
    const CycleReport r = rig.group->cycle(t);
    if (rig.group->lifecycle() == Lifecycle::kActive) CHECK(r.missed == 1 && r.received == 5);
    ++cycles, t += 0.002;
  }
  CHECK(cycles == rig.group->config().max_missed_replies);
  CHECK(rig.group->last_error() == "motor 'm5' fault code 129");
}

// A loaded host that misses enter-motor-mode replies: retried up to activation_attempts.
void test_activation_retries() {
  for (int dropped : {2, 3}) {
    Rig rig(false, [](GroupConfig& c, std::vector<SimulatedMotor>&) {
      c.reply_timeout_us = 20000;
      c.activation_attempts = 3;
    });
    for (SimulatedMotor& sm : rig.sim->motors()) sm.drop_next = dropped;
    rig.sim->motors()[0].drop_next = 0;  // one motor answers at once
    rig.sim->start();
    CHECK(rig.group->configure());
    const bool up = rig.group->activate(0.0);
    if (dropped == 2) {
      CHECK(up && rig.group->lifecycle() == Lifecycle::kActive);
    } else {
      CHECK(!up && rig.group->lifecycle() == Lifecycle::kError);
      CHECK(rig.group->last_error() ==
            "not every motor answered exit-motor-mode (the joints read before motor mode) in 3 attempts: "
            "'m2', 'm3', 'm4', 'm5', 'm6'");
    }
  }
}

// Replies count only from the master id; the bus filters everything else out.
void test_replies_only_from_the_master_id() {
  {
    Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>& m) {
      c.reply_timeout_us = 20000;
      for (SimulatedMotor& sm : m) sm.master_id = 0x10;  // the motors answer elsewhere
    });
    CHECK(rig.group->configure());
    CHECK(!rig.group->activate(0.0));
    CHECK(rig.host->counters().rx_filtered >= 6 && rig.host->counters().rx_frames == 0);
  }
  Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>& m) {
    c.master_id = 0x10;
    for (SimulatedMotor& sm : m) sm.master_id = 0x10;
  });
  CHECK(rig.up());
  rig.group->set_commands(hold(1.0), 0.0);
  CHECK(rig.group->cycle(0.0).received == 6);
}

// The three reply layouts through the whole group.
void test_group_with_each_reply_layout() {
  for (int len : {6, 7, 8}) {
    static int length;
    length = len;
    Rig rig(true, [](GroupConfig&, std::vector<SimulatedMotor>& m) {
      for (SimulatedMotor& sm : m) sm.reply_length = length;
    });
    CHECK(rig.up());
    double t = 0.0;
    for (int k = 0; k < 300; ++k, t += 0.002) {
      rig.group->set_commands(hold(20.0, 0.3), t);
      CHECK(rig.group->cycle(t).received == 6);
    }
    for (const MotorState& s : rig.group->states()) CHECK_NEAR(s.p, 0.3, 5e-3);
    CHECK(rig.group->states()[0].temperature_c == (len == 8 ? 35 : 0));
  }
}

// The mounting both ways: positions, velocities, torques and gains, and power kept.
void test_mounting_maps_both_ways() {
  const Mounting m{-1, 2.0, 0.3};
  const MitCommand c = m.to_motor(MitCommand{0.5, 1.0, 40.0, 2.0, 6.0});
  CHECK_NEAR(c.p, 0.3 - 1.0, 1e-15);
  CHECK_NEAR(c.v, -2.0, 1e-15);
  CHECK_NEAR(c.kp, 10.0, 1e-15);
  CHECK_NEAR(c.kd, 0.5, 1e-15);
  CHECK_NEAR(c.tau, -3.0, 1e-15);
  double p = c.p, v = c.v, tau = c.tau;
  m.to_joint(p, v, tau);
  CHECK_NEAR(p, 0.5, 1e-15);
  CHECK_NEAR(v, 1.0, 1e-15);
  CHECK_NEAR(tau, 6.0, 1e-15);
  CHECK_NEAR(c.tau * c.v, 6.0 * 1.0, 1e-12);  // the motor's power is the joint's
  CHECK(Mounting{}.identity() && !m.identity());
}

// A motor mounted mirrored, behind a 2:1 stage and off its zero, whose firmware's ranges are
// the straight motor's seen through that mounting, is driven along the same joint trajectory
// as a motor mounted straight: every frame carries the same codes (mirrored), every reply
// decodes to the same joint state (the two differ by rounding only). The straight motor's
// ranges are a little off symmetric, and the joints start off zero: in a symmetric range,
// zero falls between two codes, which a mirrored motor rounds the other way.
MotorRange off_symmetric_range() {
  MotorRange r;
  r.p_max = 12.6, r.v_max = 50.5, r.t_max = 18.3;
  return r;
}

MotorRange seen_through(const MotorRange& r, const Mounting& m) {
  const double s = m.scale(), g2 = m.gear_ratio * m.gear_ratio;
  auto image = [](double a, double b, double& lo, double& hi) { lo = std::min(a, b), hi = std::max(a, b); };
  MotorRange out = r;
  image(m.position_to_motor(r.p_min), m.position_to_motor(r.p_max), out.p_min, out.p_max);
  image(s * r.v_min, s * r.v_max, out.v_min, out.v_max);
  image(r.t_min / s, r.t_max / s, out.t_min, out.t_max);
  out.kp_max = r.kp_max / g2, out.kd_max = r.kd_max / g2;
  return out;
}

void straight_motors(GroupConfig& c, std::vector<SimulatedMotor>& sims) {
  for (int i = 0; i < 6; ++i) {
    c.motors[i].range = sims[i].range = off_symmetric_range();
    sims[i].p = 0.0123 + 0.05 * i;
  }
  c.reply_timeout_us = 1;
}

void test_a_mounted_motor_follows_the_straight_ones_trajectory() {
  static const Mounting mounts[6] = {{-1, 2.0, 0.7}, {1, 2.0, -1.3}, {-1, 1.0, 2.1},
                                     {1, 1.0, 0.0}, {-1, 2.0, -0.4}, {1, 2.0, 3.0}};
  auto edit_mounted = [](GroupConfig& c, std::vector<SimulatedMotor>& sims) {
    straight_motors(c, sims);
    for (int i = 0; i < 6; ++i) {
      MotorConfig& m = c.motors[i];
      const Mounting& mo = mounts[i];
      const double g = mo.gear_ratio;
      m.range = seen_through(m.range, mo), m.mounting = mo;
      m.torque_limit /= g, m.velocity_limit *= g;
      SimulatedMotor& sm = sims[i];
      sm.range = m.range, sm.torque_limit /= g;
      sm.direction = mo.direction, sm.gear_ratio = g, sm.offset = mo.offset;
    }
  };
  auto edit_straight = straight_motors;
  Rig straight(false, edit_straight), mounted(false, edit_mounted);
  for (Rig* rig : {&straight, &mounted}) {
    rig->sim->set_in_cycle(true);
    rig->group->set_after_send([rig] { rig->sim->serve_pending(); });
    CHECK(rig->up());
  }
  double t = 0.0, worst = 0.0, travelled = 0.0;
  for (int k = 0; k < 1000; ++k, t += 0.002) {
    // Torque commands from a PD on the joints as each group reports them (as the runtime's
    // controllers command the motors: kp = kd = 0). Not the motors' own PD: a zero velocity
    // is a tie between two codes of the 12-bit range, which a mirrored motor rounds the other way.
    for (Rig* rig : {&straight, &mounted}) {
      std::vector<MitCommand> c(6);
      for (int i = 0; i < 6; ++i) {
        const MotorState& s = rig->group->states()[i];
        const double target = 0.4 * std::sin(0.01 * k + i);
        c[i] = {0.0, 0.0, 0.0, 0.0, 30.0 * (target - s.p) - 1.0 * s.v + 0.5 * (i - 2.5)};
      }
      rig->group->set_commands(c, t);
      CHECK(rig->group->cycle(t).received == 6);
    }
    for (int i = 0; i < 6; ++i) {
      worst = std::max(worst, std::abs(straight.group->states()[i].p - mounted.group->states()[i].p));
      travelled = std::max(travelled, std::abs(straight.group->states()[i].p));
    }
  }
  CHECK(worst < 1e-9);
  CHECK(travelled > 0.3);  // the joints did move
  for (int i = 0; i < 6; ++i) {  // the encoders read the mounted positions
    const MotorState& s = mounted.group->states()[i];
    CHECK_NEAR(s.motor_p, mounts[i].position_to_motor(s.p), 1e-9);
  }
}

// At activation the joints are read out of motor mode; one outside its limits is refused by
// name, and no motor is ever put in motor mode or commanded.
void test_a_joint_outside_its_limits_is_refused_at_activation() {
  Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>& sims) {
    c.reply_timeout_us = 20000;
    sims[4].offset = 3.0;  // the motor's true zero: the configuration says 0
    sims[4].p = 0.1;       // reads 3.1 rad
  });
  CHECK(rig.group->configure());
  CHECK(!rig.group->activate(0.0));
  CHECK(rig.group->lifecycle() == Lifecycle::kError);
  CHECK(rig.group->states()[4].fault == kFaultOutOfLimits);
  CHECK(rig.group->last_error() ==
        "joint 'm5' reads 3.100 rad, outside its limits [-2.600, 2.600]: a wrong offset or direction, or a motor "
        "on the wrong id; not entering motor mode");
  rig.sim->stop();
  Special which;
  for (const SimulatedMotor& sm : rig.sim->motors()) {
    CHECK(!sm.enabled && !sm.has_command);
    CHECK(is_special(sm.last_frame, which) && which == Special::kExitMotorMode);
  }
}

// The reply's temperature byte through the firmware's offset; hotter than the limit latches
// the over-temperature fault and the motors leave motor mode.
void test_over_temperature_latches() {
  Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>& sims) {
    c.reply_timeout_us = 20000;
    c.max_temperature_c = 70.0;
    for (int i = 0; i < 6; ++i) c.motors[i].temperature_offset = -40, sims[i].temperature_offset = -40;
  });
  CHECK(rig.up());
  rig.group->set_commands(hold(1.0), 0.0);
  CHECK(rig.group->cycle(0.0).received == 6);
  CHECK(rig.group->states()[0].temperature_c == 35);
  rig.sim->edit([](std::vector<SimulatedMotor>& m) { m[1].temperature_c = 71.0; });
  rig.group->set_commands(hold(1.0), 0.002);
  rig.group->cycle(0.002);
  CHECK(rig.group->lifecycle() == Lifecycle::kError);
  CHECK(rig.group->states()[1].fault == kFaultOverTemperature && rig.group->states()[1].temperature_c == 71);
  CHECK(rig.group->last_error() == "motor 'm2' fault code 131");
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  rig.sim->stop();
  for (const SimulatedMotor& sm : rig.sim->motors()) CHECK(!sm.enabled);
}

// A bus that will not take frames (ENOBUFS: the interface's queue is full) never holds up a
// cycle: the frames are counted as not sent, their replies missed at once, and after
// max_missed_replies cycles the timeout fault latches as for a silent motor.
void test_a_full_interface_queue_becomes_the_missed_reply_fault() {
  Rig rig(true, [](GroupConfig& c, std::vector<SimulatedMotor>&) { c.reply_timeout_us = 500000; });
  CHECK(rig.up());
  enobufs_fd = rig.host->fd();
  double t = 0.0;
  int cycles = 0;
  while (rig.group->lifecycle() == Lifecycle::kActive && cycles < 10) {
    rig.group->set_commands(hold(1.0), t);
    const CycleReport r = rig.group->cycle(t);
    CHECK(r.sent == 0 && r.send_failed == 6 && r.missed == 6);
    ++cycles, t += 0.002;
  }
  enobufs_fd = -1;
  CHECK(cycles == rig.group->config().max_missed_replies);
  CHECK(rig.group->last_error() == "motor 'm1' fault code 129");
  CHECK(rig.group->send_failures() == 18);
  CHECK(rig.host->counters().tx_full == 24);  // and the fault's six exit-motor-mode frames
}

// A socket whose buffer is full (a peer that stopped reading) fails the send at once instead
// of blocking the bus thread: counted as a full queue.
void test_a_full_socket_never_blocks_a_send() {
  int fds[2];
  CHECK(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds) == 0);
  CanBus bus(fds[0], true);
  can_frame f{};
  f.can_id = 1, f.len = 8;
  int sent = 0;
  while (bus.send(f) && sent < 1000000) ++sent;  // nobody reads the other end
  CHECK(sent > 0 && sent < 1000000);
  CHECK(bus.counters().tx_full == 1 && bus.counters().tx_errors == 1);
  ::close(fds[1]);
}

// A frame announced by the poll but taken by another reader (the simulated motors handed
// between their thread and a host's cycle) is waited on until the deadline, never blocked on.
void test_a_frame_taken_by_another_reader_is_not_blocked_on() {
  int fds[2];
  CHECK(socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds) == 0);
  CanBus bus(fds[0], true);
  can_frame f{};
  f.can_id = 1, f.len = 8;
  CHECK(::write(fds[1], &f, sizeof f) == static_cast<ssize_t>(sizeof f));
  stolen_fd = fds[0];
  can_frame got{};
  const int r = bus.receive(got, 20000);  // 20 ms: the poll fires, the frame is gone
  stolen_fd = -1;
  CHECK(r == 0 && bus.counters().rx_frames == 0);
  CHECK(::write(fds[1], &f, sizeof f) == static_cast<ssize_t>(sizeof f));
  CHECK(bus.receive(got, 20000) == 1 && got.can_id == 1);  // the next one is read as ever
  ::close(fds[1]);
}

// Joint units at the boundary: direction, reduction and the joint range in the motor's.
void test_mounting_validated() {
  const auto problem = [](auto edit) { return config_problem(edit); };
  CHECK(problem([](GroupConfig& c) { c.motors[1].mounting.direction = 2; }) == "motor 'm2': direction must be 1 or -1");
  CHECK(problem([](GroupConfig& c) { c.motors[1].mounting.gear_ratio = 0.0; }) ==
        "motor 'm2': gear_ratio must be in (0, 1000]");
  CHECK(problem([](GroupConfig& c) { c.motors[3].mounting.gear_ratio = 6.0; }) ==
        "motor 'm4': the joint limits [-2.600, 2.600] rad are motor positions [-15.600, 15.600], outside the motor's "
        "position range");
  CHECK(problem([](GroupConfig& c) { c.motors[3].mounting.offset = 10.0; }) ==
        "motor 'm4': the joint limits [-2.600, 2.600] rad are motor positions [7.400, 12.600], outside the motor's "
        "position range");
  CHECK(problem([](GroupConfig& c) { c.max_temperature_c = 0.0; }) == "max_temperature_c must be in (0, 200] deg C");
  CHECK(problem([](GroupConfig& c) { c.motors[0].mounting = {-1, 4.0, 1.0}; }).empty());
}

}  // namespace

int main() {
  test_codec_round_trip();
  test_codec_known_frame();
  test_codec_saturates_and_refuses();
  test_reply_layouts();
  test_no_command_is_a_special_frame();
  test_closed_loop_reaches_a_position();
  test_commands_refused_unless_active();
  test_limits_are_applied_last();
  test_watchdog_damps_then_zero_torque_latched();
  test_estop_latches();
  test_motor_fault_latched_and_second_error_finalizes();
  test_lost_replies_become_a_timeout_fault();
  test_wrong_id_corrupt_and_late_replies_are_not_taken();
  test_in_cycle_motors_answer_within_the_hosts_cycle();
  test_the_motors_thread_ends_when_the_host_closes_the_bus();
  test_config_validated();
  test_group_at_the_range_tops_keeps_motor_mode();
  test_late_replies_latch();
  test_replies_queued_before_a_late_look_are_taken();
  test_activation_retries();
  test_replies_only_from_the_master_id();
  test_group_with_each_reply_layout();
  test_mounting_maps_both_ways();
  test_a_mounted_motor_follows_the_straight_ones_trajectory();
  test_a_joint_outside_its_limits_is_refused_at_activation();
  test_over_temperature_latches();
  test_a_full_interface_queue_becomes_the_missed_reply_fault();
  test_a_full_socket_never_blocks_a_send();
  test_mounting_validated();
  test_a_frame_taken_by_another_reader_is_not_blocked_on();
  return cartpush::test::finish("test_can");
}
