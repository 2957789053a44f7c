#include "cartpush/can/mit_protocol.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace cartpush::can {

const char* MotorRange::invalid() const {
  const double all[10] = {p_min, p_max, v_min, v_max, kp_min, kp_max, kd_min, kd_max, t_min, t_max};
  for (double x : all)
    if (!std::isfinite(x)) return "motor ranges must be finite";
  if (!(p_min < p_max)) return "p_min must be below p_max";
  if (!(v_min < v_max)) return "v_min must be below v_max";
  if (!(kp_min < kp_max)) return "kp_min must be below kp_max";
  if (!(kd_min < kd_max)) return "kd_min must be below kd_max";
  if (!(t_min < t_max)) return "t_min must be below t_max";
  if (kp_min < 0.0 || kd_min < 0.0) return "motor gain ranges must not be negative";
  return "";
}

uint32_t float_to_uint(double x, double lo, double hi, int bits) {
  const double span = hi - lo;
  const double top = static_cast<double>((1u << bits) - 1u);
  const double clipped = std::fmin(hi, std::fmax(lo, x));
  return static_cast<uint32_t>(std::lround((clipped - lo) * top / span));
}

double uint_to_float(uint32_t x, double lo, double hi, int bits) {
  const double top = static_cast<double>((1u << bits) - 1u);
  return lo + static_cast<double>(x) * (hi - lo) / top;
}

namespace {
uint8_t saturates(double x, double lo, double hi, uint8_t bit) { return (x < lo || x > hi) ? bit : 0; }
// A command field's code, capped at 2^bits - 2 so that no command is a special frame.
uint32_t command_code(double x, double lo, double hi, int bits) {
  return std::min(float_to_uint(x, lo, hi, bits), (1u << bits) - 2u);
}
}  // namespace

EncodeResult encode_command(uint32_t can_id, const MitCommand& c, const MotorRange& r, can_frame& out) {
  EncodeResult res;
  if (!std::isfinite(c.p) || !std::isfinite(c.v) || !std::isfinite(c.kp) || !std::isfinite(c.kd) ||
      !std::isfinite(c.tau)) {
    return res;  // refused: a non-finite value is never put on the bus
  }
  res.saturated = saturates(c.p, r.p_min, r.p_max, kSatP) | saturates(c.v, r.v_min, r.v_max, kSatV) |
                  saturates(c.kp, r.kp_min, r.kp_max, kSatKp) | saturates(c.kd, r.kd_min, r.kd_max, kSatKd) |
                  saturates(c.tau, r.t_min, r.t_max, kSatTau);
  const uint32_t p = command_code(c.p, r.p_min, r.p_max, 16);
  const uint32_t v = command_code(c.v, r.v_min, r.v_max, 12);
  const uint32_t kp = command_code(c.kp, r.kp_min, r.kp_max, 12);
  const uint32_t kd = command_code(c.kd, r.kd_min, r.kd_max, 12);
  const uint32_t t = command_code(c.tau, r.t_min, r.t_max, 12);
  std::memset(&out, 0, sizeof out);
  out.can_id = can_id;
  out.len = 8;
  out.data[0] = p >> 8;
  out.data[1] = p & 0xFF;
  out.data[2] = v >> 4;
  out.data[3] = ((v & 0xF) << 4) | (kp >> 8);
  out.data[4] = kp & 0xFF;
  out.data[5] = kd >> 4;
  out.data[6] = ((kd & 0xF) << 4) | (t >> 8);
  out.data[7] = t & 0xFF;
  res.ok = true;
  return res;
}

void encode_special(uint32_t can_id, Special which, can_frame& out) {
  std::memset(&out, 0, sizeof out);
  out.can_id = can_id;
  out.len = 8;
  std::memset(out.data, 0xFF, 7);
  out.data[7] = static_cast<uint8_t>(which);
}

bool is_special(const can_frame& f, Special& which) {
  if (f.len != 8) return false;
  for (int i = 0; i < 7; ++i)
    if (f.data[i] != 0xFF) return false;
  if (f.data[7] < 0xFC || f.data[7] > 0xFE) return false;
  which = static_cast<Special>(f.data[7]);
  return true;
}

DecodeStatus decode_command(const can_frame& f, const MotorRange& r, MitCommand& out) {
  if (f.len != 8) return DecodeStatus::kBadLength;
  const uint32_t p = (f.data[0] << 8) | f.data[1];
  const uint32_t v = (f.data[2] << 4) | (f.data[3] >> 4);
  const uint32_t kp = ((f.data[3] & 0xF) << 8) | f.data[4];
  const uint32_t kd = (f.data[5] << 4) | (f.data[6] >> 4);
  const uint32_t t = ((f.data[6] & 0xF) << 8) | f.data[7];
  out = {uint_to_float(p, r.p_min, r.p_max, 16), uint_to_float(v, r.v_min, r.v_max, 12),
         uint_to_float(kp, r.kp_min, r.kp_max, 12), uint_to_float(kd, r.kd_min, r.kd_max, 12),
         uint_to_float(t, r.t_min, r.t_max, 12)};
  return DecodeStatus::kOk;
}

void encode_reply(const MitReply& m, const MotorRange& r, int length, uint32_t master_id, can_frame& out) {
  const uint32_t p = float_to_uint(m.p, r.p_min, r.p_max, 16);
  const uint32_t v = float_to_uint(m.v, r.v_min, r.v_max, 12);
  const uint32_t t = float_to_uint(m.tau, r.t_min, r.t_max, 12);
  std::memset(&out, 0, sizeof out);
  out.can_id = master_id;
  out.len = static_cast<uint8_t>(length == 7 || length == 8 ? length : 6);
  out.data[0] = m.id;
  out.data[1] = p >> 8;
  out.data[2] = p & 0xFF;
  out.data[3] = v >> 4;
  out.data[4] = ((v & 0xF) << 4) | (t >> 8);
  out.data[5] = t & 0xFF;
  if (out.len == 7) out.data[6] = m.voltage_code;
  if (out.len == 8) {
    out.data[6] = static_cast<uint8_t>(std::fmin(255.0, std::fmax(0.0, m.temperature_c)));
    out.data[7] = m.error;
  }
}

DecodeStatus decode_reply(const can_frame& f, const MotorRange& r, MitReply& out) {
  if (f.len < 6 || f.len > 8) return DecodeStatus::kBadLength;
  const uint32_t p = (f.data[1] << 8) | f.data[2];
  const uint32_t v = (f.data[3] << 4) | (f.data[4] >> 4);
  const uint32_t t = ((f.data[4] & 0xF) << 8) | f.data[5];
  out = MitReply{};
  out.id = f.data[0];
  out.p = uint_to_float(p, r.p_min, r.p_max, 16);
  out.v = uint_to_float(v, r.v_min, r.v_max, 12);
  out.tau = uint_to_float(t, r.t_min, r.t_max, 12);
  out.length = f.len;
  if (f.len == 7) out.voltage_code = f.data[6];
  if (f.len == 8) out.temperature_c = f.data[6], out.error = f.data[7];
  return DecodeStatus::kOk;
}

}  // namespace cartpush::can
