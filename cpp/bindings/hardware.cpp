// Bindings of the motor driver and the on-robot runtime.
#include <sys/socket.h>

#include <cstring>
#include <memory>
#include <string>

#include <pybind11/stl.h>

#include "arrays.hpp"
#include "cartpush/can/can_bus.hpp"
#include "cartpush/can/mit_protocol.hpp"
#include "cartpush/can/motor_group.hpp"
#include "cartpush/can/sim_motor.hpp"
#include "cartpush/controllers.hpp"
#include "cartpush/runtime.hpp"
#include "dual_arm_handle.hpp"

namespace cartpush::bind {

namespace {

using namespace cartpush::can;

template <class T>
T take(const py::dict& d, const char* key, T fallback) {
  return d.contains(key) ? d[key].cast<T>() : fallback;
}

void reject_unknown(const py::dict& d, std::initializer_list<const char*> known, const std::string& where) {
  for (const auto& [k, v] : d) {
    const std::string key = py::str(k);
    bool ok = false;
    for (const char* name : known) ok = ok || key == name;
    if (!ok) throw py::value_error(where + ": unknown key '" + key + "'");
  }
}

MotorRange range_from(const py::dict& d, const std::string& where) {
  reject_unknown(d, {"p_min", "p_max", "v_min", "v_max", "kp_min", "kp_max", "kd_min", "kd_max", "t_min", "t_max"},
                 where);
  MotorRange r;
  r.p_min = take(d, "p_min", r.p_min), r.p_max = take(d, "p_max", r.p_max);
  r.v_min = take(d, "v_min", r.v_min), r.v_max = take(d, "v_max", r.v_max);
  r.kp_min = take(d, "kp_min", r.kp_min), r.kp_max = take(d, "kp_max", r.kp_max);
  r.kd_min = take(d, "kd_min", r.kd_min), r.kd_max = take(d, "kd_max", r.kd_max);
  r.t_min = take(d, "t_min", r.t_min), r.t_max = take(d, "t_max", r.t_max);
  return r;
}

GroupConfig group_config_from(const py::dict& d) {
  reject_unknown(d, {"motors", "reply_timeout_us", "max_missed_replies", "watchdog_timeout_s", "damping_kd",
                     "damping_duration_s"},
                 "motor group");
  GroupConfig c;
  if (!d.contains("motors")) throw py::value_error("motor group: 'motors' is missing");
  for (const auto& item : d["motors"].cast<py::list>()) {
    const py::dict m = item.cast<py::dict>();
    reject_unknown(m, {"name", "id", "range", "torque_limit", "velocity_limit", "p_min", "p_max"}, "motor");
    MotorConfig mc;
    mc.name = take<std::string>(m, "name", "motor" + std::to_string(c.motors.size() + 1));
    const int id = take<int>(m, "id", -1);
    if (id < 1 || id > 127) throw py::value_error("motor '" + mc.name + "': id must be in 1..127");
    mc.id = static_cast<uint8_t>(id);
    if (m.contains("range")) mc.range = range_from(m["range"].cast<py::dict>(), "motor '" + mc.name + "' range");
    mc.torque_limit = take(m, "torque_limit", mc.torque_limit);
    mc.velocity_limit = take(m, "velocity_limit", mc.velocity_limit);
    mc.p_min = take(m, "p_min", mc.p_min), mc.p_max = take(m, "p_max", mc.p_max);
    c.motors.push_back(mc);
  }
  c.reply_timeout_us = take<int64_t>(d, "reply_timeout_us", c.reply_timeout_us);
  c.max_missed_replies = take(d, "max_missed_replies", c.max_missed_replies);
  c.watchdog_timeout_s = take(d, "watchdog_timeout_s", c.watchdog_timeout_s);
  c.damping_kd = take(d, "damping_kd", c.damping_kd);
  c.damping_duration_s = take(d, "damping_duration_s", c.damping_duration_s);
  const std::string problem = c.validate();
  if (!problem.empty()) throw py::value_error(problem);
  return c;
}

const char* lifecycle_name(Lifecycle l) {
  switch (l) {
    case Lifecycle::kUnconfigured: return "unconfigured";
    case Lifecycle::kInactive: return "inactive";
    case Lifecycle::kActive: return "active";
    case Lifecycle::kError: return "error";
    case Lifecycle::kFinalized: return "finalized";
  }
  return "?";
}

const char* stop_name(StopMode s) {
  return s == StopMode::kNone ? "none" : (s == StopMode::kDamping ? "damping" : "zero_torque");
}

Fault fault_from(const std::string& s) {
  if (s == "none") return Fault::kNone;
  if (s == "no_reply") return Fault::kNoReply;
  if (s == "late_reply") return Fault::kLateReply;
  if (s == "corrupt_frame") return Fault::kCorruptFrame;
  if (s == "wrong_id") return Fault::kWrongId;
  if (s == "error_code") return Fault::kErrorCode;
  throw py::value_error("fault must be one of none, no_reply, late_reply, corrupt_frame, wrong_id, error_code");
}

py::bytes frame_bytes(const can_frame& f) { return py::bytes(reinterpret_cast<const char*>(f.data), f.len); }

can_frame frame_from(uint32_t id, const py::bytes& data) {
  const std::string s = data;
  if (s.size() > 8) throw py::value_error("a CAN frame carries at most 8 bytes");
  can_frame f{};
  f.can_id = id;
  f.len = static_cast<uint8_t>(s.size());
  std::memcpy(f.data, s.data(), s.size());
  return f;
}

// The six simulated motors on the far end of a socketpair, and the host's end as a bus.
struct SimulatedMotors {
  std::shared_ptr<CanBus> bus;
  std::unique_ptr<SimulatedMotorBus> sim;
};

struct GroupHandle {
  std::shared_ptr<CanBus> bus_keep;
  std::unique_ptr<MotorGroup> group;
};

}  // namespace

void bind_hardware(py::module_& m) {
  py::dict fault_codes;
  fault_codes["reply_timeout"] = kFaultReplyTimeout;
  fault_codes["overspeed"] = kFaultOverspeed;
  m.attr("HOST_FAULT_CODES") = fault_codes;

  m.def(
      "encode_command",
      [](uint32_t can_id, double p, double v, double kp, double kd, double tau, const py::dict& range) {
        can_frame f;
        const EncodeResult r = encode_command(can_id, MitCommand{p, v, kp, kd, tau}, range_from(range, "range"), f);
        if (!r.ok) throw py::value_error("MIT command values must be finite");
        return py::make_tuple(frame_bytes(f), r.saturated);
      },
      py::arg("can_id"), py::arg("p"), py::arg("v"), py::arg("kp"), py::arg("kd"), py::arg("tau"),
      py::arg("range") = py::dict(),
      "MIT command frame payload (8 bytes) and the bit mask of saturated fields (p 1, v 2, kp 4, kd 8, tau 16).");
  m.def(
      "encode_special",
      [](uint32_t can_id, const std::string& which) {
        Special s;
        if (which == "enter") s = Special::kEnterMotorMode;
        else if (which == "exit") s = Special::kExitMotorMode;
        else if (which == "zero") s = Special::kSetZero;
        else throw py::value_error("special frame must be 'enter', 'exit' or 'zero'");
        can_frame f;
        encode_special(can_id, s, f);
        return frame_bytes(f);
      },
      py::arg("can_id"), py::arg("which"), "Payload of the enter / exit motor mode or set-zero frame.");
  m.def(
      "decode_reply",
      [](const py::bytes& data, const py::dict& range) {
        MitReply r;
        if (decode_reply(frame_from(0, data), range_from(range, "range"), r) != DecodeStatus::kOk) {
          throw py::value_error("a reply frame has 6 or 8 bytes");
        }
        py::dict d;
        d["id"] = r.id, d["p"] = r.p, d["v"] = r.v, d["tau"] = r.tau, d["extended"] = r.extended;
        d["temperature_c"] = r.temperature_c, d["error"] = r.error;
        return d;
      },
      py::arg("data"), py::arg("range") = py::dict(), "Parses a 6- or 8-byte MIT reply.");

  py::class_<CanBus, std::shared_ptr<CanBus>>(m, "CanBus", "A CAN bus over a file descriptor of struct can_frame.")
      .def_static(
          "open",
          [](const std::string& ifname) {
            try {
              return std::make_shared<CanBus>(open_socketcan(ifname), true);
            } catch (const std::runtime_error& e) {
              throw py::value_error(e.what());
            }
          },
          py::arg("ifname"), "Opens a SocketCAN interface (e.g. 'can0'); needs AF_CAN (a robot, not CI).")
      .def_property_readonly("counters", [](const CanBus& b) {
        py::dict d;
        d["tx_frames"] = b.counters().tx_frames, d["rx_frames"] = b.counters().rx_frames;
        d["tx_errors"] = b.counters().tx_errors, d["rx_errors"] = b.counters().rx_errors;
        return d;
      });

  py::class_<SimulatedMotors>(m, "SimulatedMotors",
                              "Simulated MIT motors (impedance law on an inertia, own limits) on a socketpair,\n"
                              "served on their own thread; .bus is the host's end.")
      .def(py::init([](const py::list& ids, double step_s, double inertia) {
             int fds[2];
             if (socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds) != 0) throw py::value_error("socketpair failed");
             std::vector<SimulatedMotor> motors;
             for (const auto& id : ids) {
               SimulatedMotor sm;
               sm.id = id.cast<uint8_t>();
               sm.step_s = step_s;
               sm.inertia = inertia;
               motors.push_back(sm);
             }
             auto h = new SimulatedMotors{std::make_shared<CanBus>(fds[0], true),
                                          std::make_unique<SimulatedMotorBus>(fds[1], motors)};
             h->sim->start();
             return h;
           }),
           py::arg("ids"), py::arg("step_s") = 1.0 / 500.0, py::arg("inertia") = 0.02)
      .def_property_readonly("bus", [](SimulatedMotors& s) { return s.bus; })
      .def(
          "inject",
          [](SimulatedMotors& s, int index, const std::string& fault, int64_t late_us, int error_code) {
            s.sim->stop();
            auto& mo = s.sim->motors().at(index);
            mo.fault = fault_from(fault);
            mo.late_us = late_us;
            mo.error_code = static_cast<uint8_t>(error_code);
            s.sim->start();
          },
          py::arg("index"), py::arg("fault"), py::arg("late_us") = 0, py::arg("error_code") = 1,
          "Injects a fault into motor `index`: none, no_reply, late_reply, corrupt_frame, wrong_id, error_code.")
      .def("positions", [](SimulatedMotors& s) {
        std::vector<double> p;
        for (const auto& mo : s.sim->motors()) p.push_back(mo.p);
        return p;
      });

  py::class_<GroupHandle>(m, "MotorGroup",
                          "The arm motors on one bus with the lifecycle, watchdog, e-stop, limits and latched\n"
                          "faults (see cpp/include/cartpush/can/motor_group.hpp).")
      .def(py::init([](std::shared_ptr<CanBus> bus, const py::dict& config) {
             auto h = new GroupHandle{bus, nullptr};
             h->group = std::make_unique<MotorGroup>(*bus, group_config_from(config));
             return h;
           }),
           py::arg("bus"), py::arg("config"))
      .def("configure", [](GroupHandle& h) { return h.group->configure(); })
      .def("activate", [](GroupHandle& h, double now) { return h.group->activate(now); }, py::arg("now"))
      .def("deactivate", [](GroupHandle& h) { return h.group->deactivate(); })
      .def("recover", [](GroupHandle& h) { return h.group->recover(); })
      .def(
          "set_commands",
          [](GroupHandle& h, const py::handle& commands, double now) {
            const Array a = to_array(commands, "commands");
            const size_t n = h.group->config().motors.size();
            if (a.ndim() != 2 || a.shape(0) != static_cast<py::ssize_t>(n) || a.shape(1) != 5) {
              throw py::value_error("commands must have shape (" + std::to_string(n) + ", 5), got " + shape_str(a));
            }
            check_finite(a, "commands");
            std::vector<MitCommand> c(n);
            for (size_t i = 0; i < n; ++i) {
              const double* r = a.data() + 5 * i;
              c[i] = {r[0], r[1], r[2], r[3], r[4]};
            }
            return h.group->set_commands(c, now);
          },
          py::arg("commands"), py::arg("now"),
          "Commands (n, 5): p, v, kp, kd, tau per motor; False when refused (not active).")
      .def(
          "cycle",
          [](GroupHandle& h, double now) {
            CycleReport r;
            {
              py::gil_scoped_release release;
              r = h.group->cycle(now);
            }
            py::dict d;
            d["sent"] = r.sent, d["received"] = r.received, d["missed"] = r.missed;
            d["unexpected"] = r.unexpected, d["corrupt"] = r.corrupt, d["saturated"] = r.saturated;
            d["stop"] = stop_name(r.stop), d["watchdog"] = r.watchdog, d["estop"] = r.estop;
            return d;
          },
          py::arg("now"), "One bus cycle: six commands out, six replies in, state updated.")
      .def("estop", [](GroupHandle& h, double now) { h.group->estop(now); }, py::arg("now"))
      .def("reset_estop", [](GroupHandle& h) { h.group->reset_estop(); })
      .def("reset_watchdog", [](GroupHandle& h) { h.group->reset_watchdog(); })
      .def_property_readonly("lifecycle", [](const GroupHandle& h) { return lifecycle_name(h.group->lifecycle()); })
      .def_property_readonly("last_error", [](const GroupHandle& h) { return h.group->last_error(); })
      .def_property_readonly("error_count", [](const GroupHandle& h) { return h.group->error_count(); })
      .def_property_readonly("refused_commands", [](const GroupHandle& h) { return h.group->refused_commands(); })
      .def_property_readonly(
          "states",
          [](const GroupHandle& h) {
            py::list out;
            for (size_t i = 0; i < h.group->states().size(); ++i) {
              const MotorState& s = h.group->states()[i];
              py::dict d;
              d["name"] = h.group->config().motors[i].name, d["p"] = s.p, d["v"] = s.v, d["tau"] = s.tau;
              d["temperature_c"] = s.temperature_c, d["fault"] = s.fault, d["replies"] = s.replies;
              d["missed"] = s.missed;
              out.append(d);
            }
            return out;
          },
          "Per-motor state: p, v, tau, temperature, latched fault code, reply counters.")
      ;

  m.def(
      "benchmark_cycle",
      [](GroupHandle& h, SimulatedMotors& sim, int cycles, bool synchronous) {
        std::vector<double> us;
        us.reserve(cycles);
        std::vector<MitCommand> c(h.group->config().motors.size());
        {
          py::gil_scoped_release release;
          if (synchronous) {
            sim.sim->stop();
            h.group->set_after_send([&sim] { sim.sim->serve_pending(); });
          }
          const auto t0 = std::chrono::steady_clock::now();
          for (int k = 0; k < cycles && h.group->lifecycle() == Lifecycle::kActive; ++k) {
            const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            const auto a = std::chrono::steady_clock::now();
            h.group->set_commands(c, now);
            h.group->cycle(now);
            us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count());
          }
          if (synchronous) {
            h.group->set_after_send(nullptr);
            sim.sim->start();
          }
        }
        return us;
      },
      py::arg("group"), py::arg("sim"), py::arg("cycles"), py::arg("synchronous") = false,
      "Microseconds per full cycle (commands set, sent, replies in, state updated), timed in C++.\n"
      "synchronous: the simulated motors answer on this thread between send and receive, so the\n"
      "figure is the software cost without a thread hand-off. Stops early if the group faults.");

  py::class_<SimulatedBase, std::shared_ptr<SimulatedBase>>(m, "SimulatedBase", "A unicycle base for the runtime.")
      .def(py::init<>())
      .def_property_readonly("pose", [](const SimulatedBase& b) { return to_numpy(b.pose()); })
      .def_property_readonly("last_command", [](const SimulatedBase& b) { return to_numpy(b.last_command()); });

  py::class_<Runtime>(m, "Runtime",
                      "The on-robot loops: controller at control_hz, motor bus at can_hz, plans from Python.")
      .def(py::init([](DualArm& arm, GroupHandle& group, std::shared_ptr<SimulatedBase> base,
                       const std::string& controller, const py::dict& config) {
             reject_unknown(config, {"control_hz", "can_hz", "plan_timeout_s"}, "runtime");
             RuntimeConfig rc;
             rc.control_hz = take(config, "control_hz", rc.control_hz);
             rc.can_hz = take(config, "can_hz", rc.can_hz);
             rc.plan_timeout_s = take(config, "plan_timeout_s", rc.plan_timeout_s);
             try {
               return new Runtime(arm.model, *group.group, *base, make_controller(controller, arm.model), rc);
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
           }),
           py::arg("arm"), py::arg("group"), py::arg("base"), py::arg("controller") = "gob",
           py::arg("config") = py::dict(), py::keep_alive<1, 2>(), py::keep_alive<1, 3>(), py::keep_alive<1, 4>())
      .def(
          "set_plan",
          [](Runtime& r, const py::handle& z, double grasp_width, double v0, double w0) {
            Plan p;
            p.z = vector_arg<3>(z, "z");
            check_finite_scalar(grasp_width, "grasp_width");
            check_finite_scalar(v0, "v0");
            check_finite_scalar(w0, "w0");
            p.grasp_width = grasp_width, p.v0 = v0, p.w0 = w0;
            r.set_plan(p);
          },
          py::arg("z"), py::arg("grasp_width"), py::arg("v0"), py::arg("w0"),
          "The planner's latest output: arm reference z = (theta1, theta2, R), grasp width, base (v0, w0).")
      .def(
          "run_for",
          [](Runtime& r, double seconds) {
            py::gil_scoped_release release;
            r.run_for(seconds);
          },
          py::arg("seconds"), "Runs the loops on this thread (GIL released).")
      .def("start", &Runtime::start, "Runs the loops on a thread of their own.")
      .def("stop", [](Runtime& r) {
        py::gil_scoped_release release;
        r.stop();
      })
      .def_property_readonly("now", &Runtime::now_s)
      .def_property_readonly("stats", [](const Runtime& r) {
        const RuntimeStats s = r.stats();
        py::dict d;
        d["control_ticks"] = s.control_ticks, d["can_cycles"] = s.can_cycles;
        d["control_misses"] = s.control_misses, d["can_misses"] = s.can_misses;
        d["max_lateness_us"] = s.max_lateness_us, d["stale_plan_stops"] = s.stale_plan_stops;
        d["max_can_lateness_us"] = s.max_can_lateness_us;
        d["stopped_for_stale_plan"] = s.stopped_for_stale_plan, d["missed_replies"] = s.missed_replies;
        d["elapsed_s"] = s.elapsed_s;
        return d;
      });
}

}  // namespace cartpush::bind
