#include "cartpush/runtime.hpp"

#include "cartpush/loop_tick.hpp"

#include <pthread.h>
#include <sched.h>

#include <cmath>
#include <stdexcept>

namespace cartpush {

void SimulatedBase::command(double v, double w, double now_s) {
  std::lock_guard<PiMutex> lock(mutex_);
  if (t_ >= 0.0) {  // integrate the previous command up to now
    const double dt = now_s - t_;
    pose_[0] += dt * cmd_[0] * std::cos(pose_[2]);
    pose_[1] += dt * cmd_[0] * std::sin(pose_[2]);
    pose_[2] += dt * cmd_[1];
  }
  cmd_ = Eigen::Vector2d(v, w);
  t_ = now_s;
}

Eigen::Vector3d SimulatedBase::pose() const {
  std::lock_guard<PiMutex> lock(mutex_);
  return pose_;
}

Eigen::Vector2d SimulatedBase::last_command() const {
  std::lock_guard<PiMutex> lock(mutex_);
  return cmd_;
}

std::string RuntimeConfig::validate() const {
  if (!(control_hz > 0.0 && control_hz <= 20000.0)) return "control_hz must be in (0, 20000]";
  if (!(can_hz > 0.0 && can_hz <= 10000.0)) return "can_hz must be in (0, 10000]";
  if (can_hz > control_hz) return "can_hz must not exceed control_hz";
  const double ratio = control_hz / can_hz;
  if (std::abs(ratio - std::round(ratio)) > 1e-9) return "control_hz must be a whole multiple of can_hz";
  if (!(plan_timeout_s > 0.0 && plan_timeout_s <= 10.0)) return "plan_timeout_s must be in (0, 10] s";
  if (thread_priority < 0 || thread_priority > 99) return "thread_priority must be in 0..99";
  return "";
}

Runtime::Runtime(const DualArmModel& model, can::MotorGroup& group, BaseDriver& base,
                 std::unique_ptr<Controller> controller, RuntimeConfig config)
    : model_(model), group_(group), base_(base), controller_(std::move(controller)), config_(config),
      t0_(std::chrono::steady_clock::now()) {
  const std::string problem = config_.validate();
  if (!problem.empty()) throw std::invalid_argument(problem);
  if (group_.config().motors.size() != 6) throw std::invalid_argument("the runtime drives exactly six arm motors");
}

Runtime::~Runtime() { stop(); }

double Runtime::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

void Runtime::set_plan(Plan plan) {
  if (plan.stamp_s < 0.0) plan.stamp_s = now_s();
  std::lock_guard<PiMutex> lock(plan_mutex_);
  plan_ = plan;
}

RuntimeStats Runtime::stats() const {
  std::lock_guard<PiMutex> lock(stats_mutex_);
  RuntimeStats s = stats_;
  s.realtime = realtime_threads_.load() == 2;
  return s;
}

void Runtime::enter_realtime() {
  if (config_.thread_priority <= 0) return;
  sched_param param{};
  param.sched_priority = config_.thread_priority;
  if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0) ++realtime_threads_;
}

void Runtime::control_start(ControlTickState& st) {
  {
    std::lock_guard<PiMutex> lock(io_mutex_);
    st.m.q = q_, st.m.dq = dq_;
  }
  controller_->reset(st.m);
}

void Runtime::control_tick(double t, double dt, ControlTickState& st) {
  {
    std::lock_guard<PiMutex> lock(io_mutex_);
    st.m.q = q_, st.m.dq = dq_;
  }
  Plan plan;
  {
    std::lock_guard<PiMutex> lock(plan_mutex_);
    plan = plan_;
  }
  const bool stale = plan.stamp_s < 0.0 || t - plan.stamp_s > config_.plan_timeout_s;
  if (stale && !st.held) {  // safe stop: hold the arms where they are (the base stops in can_tick)
    st.hold_z = controller_->local_state().valid ? Eigen::Vector3d(controller_->local_state().psi.head<3>()) : plan.z;
    std::lock_guard<PiMutex> lock(stats_mutex_);
    ++stats_.stale_plan_stops;
  }
  st.held = stale;
  st.ref.z = st.held ? st.hold_z : plan.z;
  st.ref.grasp_width = plan.grasp_width;
  // The observers see what the motors apply until the next bus cycle: the torque last sent.
  const Vector6d tau = controller_->step(st.m, st.ref, dt, false);
  Vector6d applied;
  const LocalState& local = controller_->local_state();
  {
    std::lock_guard<PiMutex> lock(io_mutex_);
    tau_ = tau;
    if (local.valid) error_ = st.ref.z - local.psi.head<3>();
    disturbance_ = controller_->disturbance_estimate();
    held_ = st.held;
    applied = sent_tau_;
  }
  controller_->observe(applied, dt);
  std::lock_guard<PiMutex> lock(stats_mutex_);
  ++stats_.control_ticks;
  stats_.stopped_for_stale_plan = st.held;
}

void Runtime::control_loop(double until_s) {
  enter_realtime();
  using clock = std::chrono::steady_clock;
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(std::llround(1e9 / config_.control_hz)));
  const double dt = 1.0 / config_.control_hz;
  ControlTickState st;
  control_start(st);
  const double start = now_s();
  auto next = clock::now();
  while (running_.load(std::memory_order_relaxed) && now_s() < until_s) {
    next += period;
    control_tick(now_s(), dt, st);
    const TickEnd tick = wait_next_tick(next, period);
    std::lock_guard<PiMutex> lock(stats_mutex_);
    stats_.control_misses += tick.missed;
    stats_.elapsed_s = now_s() - start;
    if (tick.late_us > stats_.max_lateness_us) stats_.max_lateness_us = tick.late_us;
  }
}

void Runtime::can_tick(double t) {
  Vector6d tau, q;
  bool held;
  {
    std::lock_guard<PiMutex> lock(io_mutex_);
    tau = tau_, q = q_, held = held_;
  }
  for (int i = 0; i < 6; ++i) commands_[i] = {q[i], 0.0, 0.0, 0.0, tau[i]};  // torque mode
  if (estop_request_.load()) group_.estop(t);  // the group is this thread's alone
  group_.set_commands(commands_, t);
  {
    std::lock_guard<PiMutex> lock(io_mutex_);
    sent_tau_ = tau;
  }
  const can::CycleReport r = group_.cycle(t);
  {
    std::lock_guard<PiMutex> lock(io_mutex_);
    for (int i = 0; i < 6; ++i) q_[i] = group_.states()[i].p, dq_[i] = group_.states()[i].v;
  }
  Plan plan;
  {
    std::lock_guard<PiMutex> lock(plan_mutex_);
    plan = plan_;
  }
  // A group that is no longer driving the arms must not leave the base driving the cart.
  if (!base_stopped_ && (group_.lifecycle() != can::Lifecycle::kActive || r.estop || r.watchdog)) {
    base_stopped_ = true;
    std::lock_guard<PiMutex> lock(stats_mutex_);
    stats_.stopped_for_fault = true;
    stats_.fault_cycle = static_cast<int64_t>(stats_.can_cycles);
    stats_.fault = group_.lifecycle() != can::Lifecycle::kActive ? group_.last_error()
                                                                 : (r.estop ? "e-stop" : "command watchdog");
    for (size_t i = 0; i < group_.states().size(); ++i) {
      if (group_.states()[i].fault) {
        stats_.fault_motor = group_.config().motors[i].name;
        stats_.fault_code = group_.states()[i].fault;
        break;
      }
    }
  }
  const bool stop_base = held || base_stopped_;
  base_.command(stop_base ? 0.0 : plan.v0, stop_base ? 0.0 : plan.w0, t);
  std::lock_guard<PiMutex> lock(stats_mutex_);
  if (base_stopped_ && stats_.base_stop_cycle < 0) stats_.base_stop_cycle = static_cast<int64_t>(stats_.can_cycles);
  ++stats_.can_cycles;
  stats_.missed_replies += r.missed;
}

void Runtime::can_loop(double until_s) {
  enter_realtime();
  using clock = std::chrono::steady_clock;
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(std::llround(1e9 / config_.can_hz)));
  auto next = clock::now();
  while (running_.load(std::memory_order_relaxed) && now_s() < until_s) {
    next += period;
    can_tick(now_s());
    const TickEnd tick = wait_next_tick(next, period);
    std::lock_guard<PiMutex> lock(stats_mutex_);
    stats_.can_misses += tick.missed;
    if (tick.late_us > stats_.max_can_lateness_us) stats_.max_can_lateness_us = tick.late_us;
  }
}

void Runtime::load_joint_state() {
  std::lock_guard<PiMutex> lock(io_mutex_);
  for (int i = 0; i < 6; ++i) q_[i] = group_.states()[i].p, dq_[i] = group_.states()[i].v;
}

RuntimeStats Runtime::run_lockstep(double seconds) {
  if (running_.exchange(true)) throw std::runtime_error("the runtime is already running");
  const int64_t ratio = std::llround(config_.control_hz / config_.can_hz);
  const double dt = 1.0 / config_.control_hz;
  if (!lockstep_) {  // the first call starts the clock and the controller; later ones go on
    lockstep_ = std::make_unique<Lockstep>();
    lockstep_->t0 = now_s();
    load_joint_state();
    control_start(lockstep_->control);
  }
  Lockstep& ls = *lockstep_;
  const int64_t cycles = std::llround(seconds * config_.can_hz);
  for (int64_t k = 0; k < cycles; ++k, ++ls.cycles) {
    const int64_t tick = ls.cycles * ratio;
    can_tick(ls.t0 + static_cast<double>(tick) * dt);
    for (int64_t j = 0; j < ratio; ++j) control_tick(ls.t0 + static_cast<double>(tick + j) * dt, dt, ls.control);
  }
  {
    std::lock_guard<PiMutex> lock(stats_mutex_);
    stats_.elapsed_s = static_cast<double>(ls.cycles * ratio) * dt;
  }
  running_ = false;
  return stats();
}

void Runtime::launch(double until_s) {
  load_joint_state();
  realtime_threads_ = 0;
  can_thread_ = std::thread([this, until_s] { can_loop(until_s); });
  thread_ = std::thread([this, until_s] { control_loop(until_s); });
}

RuntimeStats Runtime::run_for(double seconds) {
  if (running_.exchange(true)) throw std::runtime_error("the runtime is already running");
  launch(now_s() + seconds);
  thread_.join();
  can_thread_.join();
  running_ = false;
  return stats();
}

void Runtime::start() {
  if (running_.exchange(true)) return;
  launch(INFINITY);
}

void Runtime::controller_state(Eigen::Vector3d& error, Eigen::Vector3d& disturbance) const {
  std::lock_guard<PiMutex> lock(io_mutex_);
  error = error_, disturbance = disturbance_;
}

void Runtime::joint_state(Vector6d& q, Vector6d& dq) const {
  std::lock_guard<PiMutex> lock(io_mutex_);
  q = q_, dq = dq_;
}

void Runtime::stop() {
  if (running_.exchange(false)) {
    if (thread_.joinable()) thread_.join();
    if (can_thread_.joinable()) can_thread_.join();
  }
}

}  // namespace cartpush
