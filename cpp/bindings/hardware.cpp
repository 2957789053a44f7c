// Bindings of the motor driver and the on-robot runtime.
#include <sys/socket.h>

#include <algorithm>
#include <cmath>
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
#include "parameters.hpp"

namespace cartpush::bind {

namespace {

using namespace cartpush::can;

// Values from Python config dicts, strictly typed: a bool is not a number, a float is not an
// integer, and every failure is a ValueError naming the key (never a pybind cast error).
bool is_bool(const py::handle& v) { return PyBool_Check(v.ptr()); }

int64_t integer(const py::handle& v, const std::string& what, int64_t lo, int64_t hi) {
  if (is_bool(v) || !PyIndex_Check(v.ptr())) throw py::value_error(what + " must be an integer, got " + shown(v));
  int overflow = 0;
  const long long x = PyLong_AsLongLongAndOverflow(py::reinterpret_steal<py::object>(PyNumber_Index(v.ptr())).ptr(),
                                                   &overflow);
  if (PyErr_Occurred()) PyErr_Clear(), overflow = 1;
  if (overflow || x < lo || x > hi) {
    throw py::value_error(what + " must be in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got " + shown(v));
  }
  return x;
}

py::dict dict_arg(const py::handle& v, const std::string& what) {
  if (!py::isinstance<py::dict>(v)) throw py::value_error(what + " must be a table (dict), got " + shown(v));
  return py::reinterpret_borrow<py::dict>(v);
}

double real_or(const py::dict& d, const char* key, double fallback, const std::string& where) {
  return d.contains(key) ? scalar_arg(d[key], where + ": " + key) : fallback;
}

int64_t integer_or(const py::dict& d, const char* key, int64_t fallback, int64_t lo, int64_t hi,
                   const std::string& where) {
  return d.contains(key) ? integer(d[key], where + ": " + key, lo, hi) : fallback;
}

void reject_unknown(const py::dict& d, std::initializer_list<const char*> known, const std::string& where) {
  for (const auto& [k, v] : d) {
    const std::string key = py::str(k);
    bool ok = false;
    for (const char* name : known) ok = ok || key == name;
    if (!ok) throw py::value_error(where + ": unknown key '" + key + "'");
  }
}

// All ten values are required: a motor's ranges are its firmware's, never a default.
MotorRange range_from(const py::handle& obj, const std::string& where) {
  const py::dict d = dict_arg(obj, where);
  static const std::initializer_list<const char*> keys = {"p_min",  "p_max",  "v_min", "v_max", "kp_min",
                                                          "kp_max", "kd_min", "kd_max", "t_min", "t_max"};
  reject_unknown(d, keys, where);
  double v[10];
  int k = 0;
  for (const char* key : keys) {
    if (!d.contains(key)) throw py::value_error(where + ": '" + key + "' is missing");
    v[k++] = scalar_arg(d[key], where + ": " + key);
  }
  MotorRange r{v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9]};
  const std::string problem = r.invalid();
  if (!problem.empty()) throw py::value_error(where + ": " + problem);
  return r;
}

GroupConfig group_config_from(const py::handle& obj) {
  const py::dict d = dict_arg(obj, "motor group");
  reject_unknown(d, {"motors", "master_id", "reply_timeout_us", "max_missed_replies", "activation_attempts",
                     "watchdog_timeout_s", "damping_kd", "damping_duration_s", "max_temperature_c"},
                 "motor group");
  GroupConfig c;
  if (!d.contains("motors")) throw py::value_error("motor group: 'motors' is missing");
  if (!py::isinstance<py::list>(d["motors"])) throw py::value_error("motor group: 'motors' must be a list");
  for (const auto& item : d["motors"].cast<py::list>()) {
    const py::dict m = dict_arg(item, "motor " + std::to_string(c.motors.size() + 1));
    MotorConfig mc;
    mc.name = "motor" + std::to_string(c.motors.size() + 1);
    if (m.contains("name")) {
      if (!py::isinstance<py::str>(m["name"])) throw py::value_error(mc.name + ": name must be a string");
      mc.name = m["name"].cast<std::string>();
    }
    const std::string who = "motor '" + mc.name + "'";
    reject_unknown(m, {"name", "id", "range", "torque_limit", "velocity_limit", "p_min", "p_max", "direction",
                       "gear_ratio", "offset", "temperature_offset"},
                   who);
    if (!m.contains("id")) throw py::value_error(who + ": 'id' is missing");
    mc.id = static_cast<uint8_t>(integer(m["id"], who + ": id", 1, 127));
    if (!m.contains("range")) throw py::value_error(who + ": 'range' is missing (the firmware's value ranges)");
    mc.range = range_from(m["range"], who + " range");
    mc.torque_limit = real_or(m, "torque_limit", mc.torque_limit, who);
    mc.velocity_limit = real_or(m, "velocity_limit", mc.velocity_limit, who);
    mc.p_min = real_or(m, "p_min", mc.p_min, who), mc.p_max = real_or(m, "p_max", mc.p_max, who);
    mc.mounting.direction = static_cast<int>(integer_or(m, "direction", 1, -1, 1, who));
    mc.mounting.gear_ratio = real_or(m, "gear_ratio", 1.0, who);
    mc.mounting.offset = real_or(m, "offset", 0.0, who);
    mc.temperature_offset = static_cast<int>(
        integer_or(m, "temperature_offset", 0, -kMaxTemperatureOffset, kMaxTemperatureOffset, who));
    c.motors.push_back(mc);
  }
  const std::string g = "motor group";
  c.master_id = static_cast<uint32_t>(integer_or(d, "master_id", c.master_id, 0, CAN_SFF_MASK, g));
  c.reply_timeout_us = integer_or(d, "reply_timeout_us", c.reply_timeout_us, 1, kMaxReplyTimeoutUs, g);
  c.max_missed_replies =
      static_cast<int>(integer_or(d, "max_missed_replies", c.max_missed_replies, 1, kMaxMissedReplies, g));
  c.activation_attempts =
      static_cast<int>(integer_or(d, "activation_attempts", c.activation_attempts, 1, kMaxActivationAttempts, g));
  c.watchdog_timeout_s = real_or(d, "watchdog_timeout_s", c.watchdog_timeout_s, g);
  c.damping_kd = real_or(d, "damping_kd", c.damping_kd, g);
  c.damping_duration_s = real_or(d, "damping_duration_s", c.damping_duration_s, g);
  c.max_temperature_c = real_or(d, "max_temperature_c", c.max_temperature_c, g);
  const std::string problem = c.validate();
  if (!problem.empty()) throw py::value_error(problem);
  return c;
}

RuntimeConfig runtime_config_from(const py::handle& obj) {
  const py::dict config = dict_arg(obj, "runtime");
  reject_unknown(config, {"control_hz", "can_hz", "plan_timeout_s", "thread_priority"}, "runtime");
  RuntimeConfig rc;
  rc.control_hz = real_or(config, "control_hz", rc.control_hz, "runtime");
  rc.can_hz = real_or(config, "can_hz", rc.can_hz, "runtime");
  rc.plan_timeout_s = real_or(config, "plan_timeout_s", rc.plan_timeout_s, "runtime");
  rc.thread_priority = static_cast<int>(integer_or(config, "thread_priority", rc.thread_priority, 0, 99, "runtime"));
  const std::string problem = rc.validate();
  if (!problem.empty()) throw py::value_error(problem);
  return rc;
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

// The simulated motors answer on the group's thread, between its send and its read.
// How long Runtime.run_for / run_lockstep run.
double run_seconds(const py::handle& seconds_arg) {
  const double seconds = scalar_arg(seconds_arg, "seconds");
  if (!(seconds > 0.0 && seconds <= 3600.0)) throw py::value_error("seconds must be in (0, 3600]");
  return seconds;
}

void serve_in_cycle(MotorGroup& group, SimulatedMotorBus* sim) {
  sim->set_in_cycle(true);
  group.set_after_send([sim] { sim->serve_pending(); });
}

}  // namespace

void bind_hardware(py::module_& m) {
  py::dict fault_codes;
  fault_codes["reply_timeout"] = kFaultReplyTimeout;
  fault_codes["overspeed"] = kFaultOverspeed;
  m.attr("HOST_FAULT_CODES") = fault_codes;

  m.def(
      "encode_command",
      [](const py::handle& can_id, const py::handle& p, const py::handle& v, const py::handle& kp,
         const py::handle& kd, const py::handle& tau, const py::handle& range) {
        const MotorRange r = range_from(range, "range");
        const uint32_t id = static_cast<uint32_t>(integer(can_id, "can_id", 0, CAN_SFF_MASK));
        double x[5];
        const py::handle args[5] = {p, v, kp, kd, tau};
        const char* names[5] = {"p", "v", "kp", "kd", "tau"};
        for (int k = 0; k < 5; ++k) x[k] = scalar_arg(args[k], names[k]);  // finite numbers only
        can_frame f;
        const EncodeResult e = encode_command(id, MitCommand{x[0], x[1], x[2], x[3], x[4]}, r, f);
        if (!e.ok) throw py::value_error("MIT command values must be finite");
        return py::make_tuple(frame_bytes(f), e.saturated);
      },
      py::arg("can_id"), py::arg("p"), py::arg("v"), py::arg("kp"), py::arg("kd"), py::arg("tau"), py::arg("range"),
      "MIT command frame payload (8 bytes) and the bit mask of saturated fields (p 1, v 2, kp 4, kd 8, tau 16).\n"
      "range: the motor's ten firmware values (p_min ... t_max). Codes are the nearest, capped at 2^n - 2\n"
      "so that no command is a special frame.");
  m.def(
      "encode_special",
      [](const py::handle& can_id, const std::string& which) {
        Special s;
        if (which == "enter") s = Special::kEnterMotorMode;
        else if (which == "exit") s = Special::kExitMotorMode;
        else if (which == "zero") s = Special::kSetZero;
        else throw py::value_error("special frame must be 'enter', 'exit' or 'zero'");
        can_frame f;
        encode_special(static_cast<uint32_t>(integer(can_id, "can_id", 0, CAN_SFF_MASK)), s, f);
        return frame_bytes(f);
      },
      py::arg("can_id"), py::arg("which"), "Payload of the enter / exit motor mode or set-zero frame.");
  m.def(
      "decode_reply",
      [](const py::handle& data, const py::handle& range) {
        const MotorRange rg = range_from(range, "range");
        if (!py::isinstance<py::bytes>(data)) throw py::value_error("data must be bytes, got " + shown(data));
        const std::string raw = data.cast<std::string>();
        if (raw.size() < 6 || raw.size() > 8) {
          throw py::value_error("a reply frame has 6, 7 or 8 bytes, got " + std::to_string(raw.size()));
        }
        MitReply r;
        decode_reply(frame_from(0, py::bytes(raw)), rg, r);
        py::dict d;
        d["id"] = r.id, d["p"] = r.p, d["v"] = r.v, d["tau"] = r.tau, d["length"] = r.length;
        d["voltage_code"] = r.voltage_code, d["temperature_c"] = r.temperature_c, d["error"] = r.error;
        return d;
      },
      py::arg("data"), py::arg("range"),
      "Parses an MIT reply in any of its three layouts: 6 bytes (id, p, v, tau), 7 (+ supply voltage\n"
      "code), 8 (+ temperature, error code).");
  m.def(
      "validate_robot_config",
      [](const py::handle& group, const py::handle& runtime) {
        group_config_from(group);
        runtime_config_from(runtime);
      },
      py::arg("group"), py::arg("runtime"),
      "Checks a motor group and a runtime configuration as the C++ core will; ValueError naming the problem.");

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
      .def_static(
          "from_fd",
          [](int fd) {
            if (fd < 0) throw py::value_error("fd must be an open file descriptor, got " + std::to_string(fd));
            return std::make_shared<CanBus>(fd, true);
          },
          py::arg("fd"),
          "A bus over an open descriptor of struct can_frame messages (a SOCK_SEQPACKET socket); it\n"
          "takes the descriptor over and closes it.")
      .def_property_readonly("counters", [](const CanBus& b) {
        py::dict d;
        d["tx_frames"] = b.counters().tx_frames, d["rx_frames"] = b.counters().rx_frames;
        d["tx_errors"] = b.counters().tx_errors, d["rx_errors"] = b.counters().rx_errors;
        d["rx_filtered"] = b.counters().rx_filtered, d["tx_full"] = b.counters().tx_full;
        return d;
      });

  py::class_<SimulatedMotors>(m, "SimulatedMotors",
                              "Simulated MIT motors (impedance law on an inertia, own limits) on a socketpair,\n"
                              "served on their own thread; .bus is the host's end. Built from a motor group\n"
                              "configuration: the same ids, ranges, joint limits and master id. `offsets`: the\n"
                              "motors' true offsets (default: the configuration's); `positions`: the joints at rest\n"
                              "at power-up (default 0), set before the first frame is answered.")
      .def(py::init([](const py::handle& config, double step_s, double inertia, int reply_length, bool external,
                       int fd, const py::handle& offsets, const py::handle& positions) {
             const GroupConfig gc = group_config_from(config);
             std::vector<double> true_offsets, joints(gc.motors.size(), 0.0);
             for (const MotorConfig& mc : gc.motors) true_offsets.push_back(mc.mounting.offset);
             // one value a motor, finite: in place of the default where given
             auto per_motor = [&](const py::handle& h, const char* name, std::vector<double>& out) {
               if (h.is_none()) return;
               const Array a = to_array(h, name);
               if (a.ndim() != 1 || a.shape(0) != static_cast<py::ssize_t>(gc.motors.size())) {
                 throw py::value_error(std::string(name) + " must have shape (" + std::to_string(gc.motors.size()) +
                                       ",), got " + shape_str(a));
               }
               check_finite(a, name);
               std::copy(a.data(), a.data() + a.shape(0), out.begin());
             };
             per_motor(offsets, "offsets", true_offsets);
             per_motor(positions, "positions", joints);
             if (!(step_s > 0.0 && std::isfinite(step_s))) throw py::value_error("step_s must be positive");
             if (!(inertia > 0.0 && std::isfinite(inertia))) throw py::value_error("inertia must be positive");
             if (reply_length < 6 || reply_length > 8) throw py::value_error("reply_length must be 6, 7 or 8");
             int fds[2] = {-1, fd};  // fd >= 0: serve on it (a connection), the host's end is elsewhere
             if (fd < 0 && socketpair(AF_UNIX, SOCK_SEQPACKET, 0, fds) != 0) throw py::value_error("socketpair failed");
             std::vector<SimulatedMotor> motors;
             for (const MotorConfig& mc : gc.motors) {
               SimulatedMotor sm;
               sm.id = mc.id;
               sm.direction = mc.mounting.direction, sm.gear_ratio = mc.mounting.gear_ratio;
               sm.p = joints[motors.size()];
               sm.offset = true_offsets[motors.size()];
               sm.temperature_offset = mc.temperature_offset;
               sm.range = mc.range;
               sm.torque_limit = std::min(-mc.range.t_min, mc.range.t_max);
               sm.p_min = mc.p_min, sm.p_max = mc.p_max;
               sm.master_id = gc.master_id;
               sm.reply_length = reply_length;
               sm.step_s = step_s;
               sm.inertia = inertia;
               sm.external = external;
               motors.push_back(sm);
             }
             auto h = new SimulatedMotors{fds[0] >= 0 ? std::make_shared<CanBus>(fds[0], true) : nullptr,
                                          std::make_unique<SimulatedMotorBus>(fds[1], motors)};
             h->sim->start();
             return h;
           }),
           py::arg("config"), py::arg("step_s") = 1.0 / 500.0, py::arg("inertia") = 0.02, py::arg("reply_length") = 8,
           py::arg("external") = false, py::arg("fd") = -1, py::arg("offsets") = py::none(),
           py::arg("positions") = py::none())
      .def(
          "exchange",
          [](SimulatedMotors& s, const py::handle& q, const py::handle& dq) {
            const size_t n = s.sim->motors().size();
            const std::string shape = "(" + std::to_string(n) + ",)";
            double tau[16] = {};
            const Array qa = to_array(q, "q"), da = to_array(dq, "dq");
            for (const auto* a : {&qa, &da}) {
              if (a->ndim() != 1 || a->shape(0) != static_cast<py::ssize_t>(n)) {
                throw py::value_error(std::string(a == &qa ? "q" : "dq") + " must have shape " + shape + ", got " +
                                      shape_str(*a));
              }
            }
            check_finite(qa, "q");
            check_finite(da, "dq");
            s.sim->exchange(qa.data(), da.data(), tau, n);
            py::array_t<double> out(static_cast<py::ssize_t>(n));
            std::copy(tau, tau + n, out.mutable_data());
            return out;
          },
          py::arg("q"), py::arg("dq"),
          "External motors (external=True): sets the joints' positions and velocities, as a physics\n"
          "simulation has them, and returns the torques the motors apply there (their impedance law\n"
          "on the last command; 0 out of motor mode).")
      .def(
          "impedance",
          [](SimulatedMotors& s) {
            const size_t n = s.sim->motors().size();
            py::array_t<double> out({static_cast<py::ssize_t>(n), py::ssize_t{5}});
            s.sim->impedance(out.mutable_data(), n);
            return out;
          },
          "External motors: each one's impedance law as it stands, rows (kp, kd, p_cmd, v_cmd, tau_ff);\n"
          "zeros out of motor mode. For a physics simulation that evaluates the law at every step itself.")
      .def_property_readonly(
          "torque_limits",
          [](SimulatedMotors& s) {
            std::vector<double> t;
            for (const auto& mo : s.sim->motors()) t.push_back(mo.gear_ratio * mo.torque_limit);
            return t;
          },
          "Each joint's torque limit (N m): the motor's own, where its impedance law saturates, times\n"
          "the reduction.")
      .def_property_readonly("bus", [](SimulatedMotors& s) { return s.bus; })
      .def(
          "inject",
          [](SimulatedMotors& s, int index, const std::string& fault, int64_t late_us, int error_code) {
            const Fault f = fault_from(fault);
            if (error_code < 0 || error_code > 255) throw py::value_error("error_code must be in 0..255");
            const int n = static_cast<int>(s.sim->motors().size());
            if (index < 0 || index >= n) throw py::value_error("index must be in 0.." + std::to_string(n - 1));
            s.sim->edit([&](std::vector<SimulatedMotor>& motors) {
              motors[index].fault = f;
              motors[index].late_us = late_us;
              motors[index].error_code = static_cast<uint8_t>(error_code);
            });
          },
          py::arg("index"), py::arg("fault"), py::arg("late_us") = 0, py::arg("error_code") = 1,
          "Injects a fault into motor `index`: none, no_reply, late_reply, corrupt_frame, wrong_id, error_code.")
      .def(
          "drop_replies",
          [](SimulatedMotors& s, int n) {
            s.sim->edit([&](std::vector<SimulatedMotor>& motors) {
              for (auto& mo : motors) mo.drop_next = n;
            });
          },
          py::arg("n"), "Every motor leaves its next n frames unanswered (a transient loss), then answers again.")
      .def(
          "set_temperature",
          [](SimulatedMotors& s, int index, const py::handle& celsius) {
            const double t = scalar_arg(celsius, "celsius");
            const int n = static_cast<int>(s.sim->motors().size());
            if (index < 0 || index >= n) throw py::value_error("index must be in 0.." + std::to_string(n - 1));
            s.sim->edit([&](std::vector<SimulatedMotor>& motors) { motors[index].temperature_c = t; });
          },
          py::arg("index"), py::arg("celsius"),
          "Motor `index`'s winding temperature (deg C), reported through its firmware's byte encoding.")
      .def(
          "set_positions",
          [](SimulatedMotors& s, const py::handle& positions) {
            const Array a = to_array(positions, "positions");
            const size_t n = s.sim->motors().size();
            if (a.ndim() != 1 || a.shape(0) != static_cast<py::ssize_t>(n)) {
              throw py::value_error("positions must have shape (" + std::to_string(n) + ",), got " + shape_str(a));
            }
            check_finite(a, "positions");
            s.sim->edit([&](std::vector<SimulatedMotor>& motors) {
              for (size_t i = 0; i < n; ++i) motors[i].p = a.data()[i], motors[i].v = 0.0;
            });
          },
          py::arg("positions"), "Puts the motors at rest at these joint positions (rad), e.g. a push pose.")
      .def("motor_positions", [](SimulatedMotors& s) {
        return s.sim->edit([](const std::vector<SimulatedMotor>& motors) {
          std::vector<double> p;
          for (const auto& mo : motors) p.push_back(mo.motor_position());
          return p;
        });
      }, "What each motor's encoder reads (rad, motor side): offset + direction * gear_ratio * joint.")
      .def("positions", [](SimulatedMotors& s) {
        return s.sim->edit([](const std::vector<SimulatedMotor>& motors) {
          std::vector<double> p;
          for (const auto& mo : motors) p.push_back(mo.p);
          return p;
        });
      })
      .def("enabled", [](SimulatedMotors& s) {
        return s.sim->edit([](const std::vector<SimulatedMotor>& motors) {
          std::vector<bool> e;
          for (const auto& mo : motors) e.push_back(mo.enabled);
          return e;
        });
      }, "Whether each motor is in motor mode.")
      .def("last_frames", [](SimulatedMotors& s) {
        const std::vector<can_frame> frames = s.sim->edit([](const std::vector<SimulatedMotor>& motors) {
          std::vector<can_frame> f;
          for (const auto& mo : motors) f.push_back(mo.last_frame);
          return f;
        });
        py::list out;
        for (const can_frame& f : frames) out.append(py::make_tuple(f.can_id, frame_bytes(f)));
        return out;
      }, "(can_id, payload) of the last frame each motor received.")
      .def_property_readonly("in_cycle", [](SimulatedMotors& s) { return s.sim->in_cycle(); },
                             "Whether the motors answer in a motor group's own bus cycle (MotorGroup.serve_in_cycle).");

  py::class_<GroupHandle>(m, "MotorGroup",
                          "The arm motors on one bus with the lifecycle, watchdog, e-stop, limits and latched\n"
                          "faults (see cpp/include/cartpush/can/motor_group.hpp).")
      .def(py::init([](std::shared_ptr<CanBus> bus, const py::handle& config) {
             auto h = new GroupHandle{bus, nullptr};
             h->group = std::make_unique<MotorGroup>(*bus, group_config_from(config));
             return h;
           }),
           py::arg("bus"), py::arg("config"))
      .def(
          "serve_in_cycle",
          [](GroupHandle& h, SimulatedMotors& s) {
            if (s.bus == nullptr || s.bus.get() != h.bus_keep.get()) {
              throw py::value_error("the simulated motors are not on this group's bus");
            }
            if (h.group->lifecycle() != Lifecycle::kUnconfigured && h.group->lifecycle() != Lifecycle::kInactive) {
              throw py::value_error("serve_in_cycle must come before the motors are activated");
            }
            serve_in_cycle(*h.group, s.sim.get());
          },
          py::arg("motors"), py::keep_alive<1, 2>(),
          "The simulated motors on this group's bus answer in the group's own bus cycle, on its\n"
          "thread, between the send and the read (late replies still come late): a loaded machine\n"
          "without a real-time kernel then cannot make them miss a reply, as a motor's own\n"
          "microcontroller never does. Before activate().")
      .def("configure", [](GroupHandle& h) { return h.group->configure(); })
      .def(
          "activate",
          [](GroupHandle& h, const py::handle& now) {
            const double t = scalar_arg(now, "now");
            py::gil_scoped_release release;  // it waits for the motors' replies
            return h.group->activate(t);
          },
          py::arg("now"))
      .def(
          "probe",
          [](GroupHandle& h, const py::handle& now) {
            const double t = scalar_arg(now, "now");
            py::gil_scoped_release release;
            return h.group->probe(t);
          },
          py::arg("now"),
          "Reads every motor's state without entering motor mode (exit-motor-mode frames, whose\n"
          "replies carry it), from inactive only: False (last_error says why) if one did not answer.")
      .def("deactivate", [](GroupHandle& h) {
        py::gil_scoped_release release;
        return h.group->deactivate();
      })
      .def("recover", [](GroupHandle& h) { return h.group->recover(); })
      .def(
          "set_commands",
          [](GroupHandle& h, const py::handle& commands, const py::handle& now_arg) {
            const double now = scalar_arg(now_arg, "now");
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
          [](GroupHandle& h, const py::handle& now_arg) {
            const double now = scalar_arg(now_arg, "now");
            CycleReport r;
            {
              py::gil_scoped_release release;
              r = h.group->cycle(now);
            }
            py::dict d;
            d["sent"] = r.sent, d["received"] = r.received, d["missed"] = r.missed, d["late"] = r.late;
            d["unexpected"] = r.unexpected, d["corrupt"] = r.corrupt, d["saturated"] = r.saturated;
            d["send_failed"] = r.send_failed;
            d["stop"] = stop_name(r.stop), d["watchdog"] = r.watchdog, d["estop"] = r.estop;
            return d;
          },
          py::arg("now"), "One bus cycle: six commands out, six replies in, state updated.")
      .def("estop", [](GroupHandle& h, const py::handle& now) { h.group->estop(scalar_arg(now, "now")); }, py::arg("now"))
      .def("reset_estop", [](GroupHandle& h) { h.group->reset_estop(); })
      .def("reset_watchdog", [](GroupHandle& h) { h.group->reset_watchdog(); })
      .def_property_readonly("lifecycle", [](const GroupHandle& h) { return lifecycle_name(h.group->lifecycle()); })
      .def_property_readonly("last_error", [](const GroupHandle& h) { return h.group->last_error(); })
      .def_property_readonly("error_count", [](const GroupHandle& h) { return h.group->error_count(); })
      .def_property_readonly("refused_commands", [](const GroupHandle& h) { return h.group->refused_commands(); })
      .def_property_readonly("send_failures", [](const GroupHandle& h) { return h.group->send_failures(); },
                             "Frames the bus did not take (ENOBUFS, a full queue), each a missed reply.")
      .def_property_readonly(
          "states",
          [](const GroupHandle& h) {
            py::list out;
            for (size_t i = 0; i < h.group->states().size(); ++i) {
              const MotorState& s = h.group->states()[i];
              py::dict d;
              d["name"] = h.group->config().motors[i].name, d["p"] = s.p, d["v"] = s.v, d["tau"] = s.tau;
              d["temperature_c"] = s.temperature_c, d["fault"] = s.fault, d["replies"] = s.replies;
              d["missed"] = s.missed, d["late"] = s.late, d["motor_p"] = s.motor_p;
              out.append(d);
            }
            return out;
          },
          "Per-motor state: the joint's p, v, tau (through the motor's mounting), the temperature,\n"
          "the latched fault code, reply counters, and motor_p, the motor's own position reading.")
      ;

  m.def(
      "benchmark_cycle",
      [](GroupHandle& h, SimulatedMotors& sim, int cycles, bool synchronous, bool batched) {
        std::vector<double> us, motors_us;
        us.reserve(cycles), motors_us.reserve(cycles);
        std::vector<MitCommand> c(h.group->config().motors.size());
        {
          py::gil_scoped_release release;
          const bool was_in_cycle = sim.sim->in_cycle();
          double in_motors = 0.0;  // the simulated motors' own time inside the cycle (synchronous)
          if (synchronous) {
            sim.sim->set_in_cycle(true);
            h.group->set_after_send([&sim, &in_motors] {
              const auto a = std::chrono::steady_clock::now();
              sim.sim->serve_pending();
              in_motors += std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count();
            });
          }
          h.bus_keep->set_batched(batched);
          const auto t0 = std::chrono::steady_clock::now();
          for (int k = 0; k < cycles && h.group->lifecycle() == Lifecycle::kActive; ++k) {
            const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            in_motors = 0.0;
            const auto a = std::chrono::steady_clock::now();
            h.group->set_commands(c, now);
            h.group->cycle(now);
            us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - a).count());
            motors_us.push_back(in_motors);
          }
          h.bus_keep->set_batched(true);
          if (synchronous) {
            if (was_in_cycle) {
              serve_in_cycle(*h.group, sim.sim.get());
            } else {
              h.group->set_after_send(nullptr);
              sim.sim->set_in_cycle(false);
            }
          }
        }
        py::dict out;
        out["cycle_us"] = us, out["motors_us"] = motors_us;
        return out;
      },
      py::arg("group"), py::arg("sim"), py::arg("cycles"), py::arg("synchronous") = false, py::arg("batched") = true,
      "Microseconds per full cycle (commands set, sent, replies in, state updated), timed in C++:\n"
      "{'cycle_us': [...], 'motors_us': [...]}, the second the simulated motors' own share of each\n"
      "cycle (synchronous: they answer on this thread between send and receive, so the cycle has\n"
      "no thread hand-off; else 0). batched: the bus's sendmmsg / recvmmsg (False: a system call\n"
      "a frame, as before). Stops early if the group faults.");

  py::class_<SimulatedBase, std::shared_ptr<SimulatedBase>>(m, "SimulatedBase", "A unicycle base for the runtime.")
      .def(py::init<>())
      .def_property_readonly("pose", [](const SimulatedBase& b) { return to_numpy(b.pose()); })
      .def_property_readonly("last_command", [](const SimulatedBase& b) { return to_numpy(b.last_command()); });

  py::class_<Runtime>(m, "Runtime",
                      "The on-robot loops: controller at control_hz, motor bus at can_hz, plans from Python.")
      .def(py::init([](DualArm& arm, GroupHandle& group, std::shared_ptr<SimulatedBase> base,
                       const std::string& controller, const py::handle& config, const py::dict& params) {
             const RuntimeConfig rc = runtime_config_from(config);
             try {
               return new Runtime(arm.model, *group.group, *base,
                                  make_controller(controller, arm.model, to_parameters(params)), rc);
             } catch (const std::invalid_argument& e) {
               throw py::value_error(e.what());
             }
           }),
           py::arg("arm"), py::arg("group"), py::arg("base"), py::arg("controller") = "gob",
           py::arg("config") = py::dict(), py::arg("params") = py::dict(), py::keep_alive<1, 2>(),
           py::keep_alive<1, 3>(), py::keep_alive<1, 4>())
      .def(
          "set_plan",
          [](Runtime& r, const py::handle& z, const py::handle& grasp_width, const py::handle& v0,
             const py::handle& w0) {
            Plan p;
            p.z = vector_arg<3>(z, "z");
            p.grasp_width = scalar_arg(grasp_width, "grasp_width"), p.v0 = scalar_arg(v0, "v0"), p.w0 = scalar_arg(w0, "w0");
            r.set_plan(p);
          },
          py::arg("z"), py::arg("grasp_width"), py::arg("v0"), py::arg("w0"),
          "The planner's latest output: arm reference z = (theta1, theta2, R), grasp width, base (v0, w0).")
      .def(
          "run_for",
          [](Runtime& r, const py::handle& seconds_arg) {
            const double seconds = run_seconds(seconds_arg);
            py::gil_scoped_release release;
            r.run_for(seconds);
          },
          py::arg("seconds"), "Runs the loops for `seconds` on threads of their own (GIL released meanwhile).")
      .def(
          "run_lockstep",
          [](Runtime& r, const py::handle& seconds_arg) {
            const double seconds = run_seconds(seconds_arg);
            py::gil_scoped_release release;
            r.run_lockstep(seconds);
          },
          py::arg("seconds"),
          "The same loops on this thread in lockstep on a simulated clock (a bus cycle, then\n"
          "control_hz / can_hz controller ticks, per bus period): deterministic with simulated\n"
          "motors served in the cycle. For tests and replays; no deadline is kept.")
      .def("start", &Runtime::start, "Runs the loops on threads of their own, until stop().")
      .def("estop", &Runtime::estop,
           "E-stop from any thread: the bus thread stops the motors (latched) and commands the base to zero.")
      .def("stop", [](Runtime& r) {
        py::gil_scoped_release release;
        r.stop();
      })
      .def_property_readonly("now", &Runtime::now_s)
      .def_property_readonly(
          "joint_state",
          [](const Runtime& r) {
            Vector6d q, dq;
            r.joint_state(q, dq);
            return py::make_tuple(to_numpy(q), to_numpy(dq));
          },
          "(q, dq): the arm joints as the motors last reported them.")
      .def_property_readonly(
          "controller_state",
          [](const Runtime& r) {
            Eigen::Vector3d e, xi;
            r.controller_state(e, xi);
            return py::make_tuple(to_numpy(e), to_numpy(xi));
          },
          "(z_d - z, xi_hat) of the controller's last tick, in local coordinates (theta1, theta2, R).")
      .def_property_readonly("stats", [](const Runtime& r) {
        const RuntimeStats s = r.stats();
        py::dict d;
        d["control_ticks"] = s.control_ticks, d["can_cycles"] = s.can_cycles;
        d["control_misses"] = s.control_misses, d["can_misses"] = s.can_misses;
        d["max_lateness_us"] = s.max_lateness_us, d["stale_plan_stops"] = s.stale_plan_stops;
        d["max_can_lateness_us"] = s.max_can_lateness_us;
        d["stopped_for_stale_plan"] = s.stopped_for_stale_plan, d["missed_replies"] = s.missed_replies;
        d["elapsed_s"] = s.elapsed_s, d["realtime"] = s.realtime;
        d["stopped_for_fault"] = s.stopped_for_fault, d["fault"] = s.fault;
        d["fault_motor"] = s.fault_motor, d["fault_code"] = s.fault_code;
        d["fault_cycle"] = s.fault_cycle, d["base_stop_cycle"] = s.base_stop_cycle;
        return d;
      });
}

}  // namespace cartpush::bind
