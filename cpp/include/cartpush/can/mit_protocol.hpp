// The MIT ("Mini Cheetah") CAN protocol of the arm motors: pure frame builders and parsers.
//
// Command (8 bytes, to the motor's id): position 16 bit, velocity 12, kp 12, kd 12,
// feed-forward torque 12, each linear in the motor model's range:
//   [p15..8][p7..0][v11..4][v3..0|kp11..8][kp7..0][kd11..4][kd3..0|t11..8][t7..0]
// Special frames: FF FF FF FF FF FF FF FC (enter motor mode), ..FD (exit), ..FE (set zero).
// Reply, 6-byte form: [id][p15..8][p7..0][v11..4][v3..0|t11..8][t7..0]
// Reply, 8-byte form: the same plus [temperature, deg C][error code, 0 = none].
#pragma once

#include <cstdint>

#include <linux/can.h>

namespace cartpush::can {

// Value ranges of one motor model (the same numbers must be configured in its firmware).
struct MotorRange {
  double p_min = -12.5, p_max = 12.5;   // rad
  double v_min = -50.0, v_max = 50.0;   // rad/s
  double kp_min = 0.0, kp_max = 500.0;  // N m / rad
  double kd_min = 0.0, kd_max = 5.0;    // N m s / rad
  double t_min = -18.0, t_max = 18.0;   // N m
  // An empty string when the ranges are valid, else what is wrong.
  const char* invalid() const;
};

struct MitCommand {
  double p = 0.0, v = 0.0, kp = 0.0, kd = 0.0, tau = 0.0;
};

struct MitReply {
  uint8_t id = 0;
  double p = 0.0, v = 0.0, tau = 0.0;
  bool extended = false;  // the 8-byte form
  int temperature_c = 0;
  uint8_t error = 0;  // 0 = no fault
};

enum class Special : uint8_t { kEnterMotorMode = 0xFC, kExitMotorMode = 0xFD, kSetZero = 0xFE };

// Bits of EncodeResult::saturated: which fields were outside the range and saturated.
enum SaturatedField : uint8_t { kSatP = 1, kSatV = 2, kSatKp = 4, kSatKd = 8, kSatTau = 16 };

struct EncodeResult {
  bool ok = false;        // false: a non-finite value; nothing was written to the frame
  uint8_t saturated = 0;  // SaturatedField bits
};

enum class DecodeStatus { kOk, kBadLength, kNotAReply };

uint32_t float_to_uint(double x, double lo, double hi, int bits);
double uint_to_float(uint32_t x, double lo, double hi, int bits);

EncodeResult encode_command(uint32_t can_id, const MitCommand& cmd, const MotorRange& range, can_frame& out);
void encode_special(uint32_t can_id, Special which, can_frame& out);
// Whether `f` is a special frame, and which.
bool is_special(const can_frame& f, Special& which);
DecodeStatus decode_command(const can_frame& f, const MotorRange& range, MitCommand& out);
void encode_reply(const MitReply& reply, const MotorRange& range, bool extended, can_frame& out);
DecodeStatus decode_reply(const can_frame& f, const MotorRange& range, MitReply& out);

}  // namespace cartpush::can
