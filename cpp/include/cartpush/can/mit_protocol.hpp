// The MIT ("Mini Cheetah") CAN protocol of the arm motors: pure frame builders and parsers.
//
// Command (8 bytes, to the motor's id): position 16 bit, velocity 12, kp 12, kd 12,
// feed-forward torque 12, each linear in the motor model's range:
//   [p15..8][p7..0][v11..4][v3..0|kp11..8][kp7..0][kd11..4][kd3..0|t11..8][t7..0]
// Special frames: FF FF FF FF FF FF FF FC (enter motor mode), ..FD (exit), ..FE (set zero).
// Command codes are capped at 2^n - 2 (0xFFFE, 0xFFE): a command at the top of every range
// would otherwise be FF FF FF FF FF FF FF Fx, which the firmware reads as a special frame
// (tau near its maximum gives ..FD, exit motor mode).
// Values are rounded to the nearest code (most drivers truncate: a one-code difference);
// decoding returns the code's value, so a round trip is within half a code.
//
// Replies go to the host's (master) id; three layouts exist in the field:
//   6 bytes: [id][p15..8][p7..0][v11..4][v3..0|t11..8][t7..0]   (Ben Katz's motor controller)
//   7 bytes: the same plus [supply voltage, 8-bit code of the firmware's VB range]
//            (later forks of that firmware)
//   8 bytes: the same as 6 plus [temperature, deg C][error code, 0 = none]
//            (CubeMars AK series in MIT mode)
#pragma once

#include <cstdint>

#include <linux/can.h>

namespace cartpush::can {

// Value ranges of one motor model: they must be the numbers its firmware uses, which differ
// between models and firmware versions (see examples/robot.toml for where ours come from).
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
  int length = 6;            // the layout: 6, 7 or 8 data bytes
  uint8_t voltage_code = 0;  // 7-byte layout
  int temperature_c = 0;     // 8-byte layout
  uint8_t error = 0;         // 8-byte layout; 0 = no fault
};

enum class Special : uint8_t { kEnterMotorMode = 0xFC, kExitMotorMode = 0xFD, kSetZero = 0xFE };

// Bits of EncodeResult::saturated: which fields were outside the range and saturated.
enum SaturatedField : uint8_t { kSatP = 1, kSatV = 2, kSatKp = 4, kSatKd = 8, kSatTau = 16 };

struct EncodeResult {
  bool ok = false;        // false: a non-finite value; nothing was written to the frame
  uint8_t saturated = 0;  // SaturatedField bits
};

enum class DecodeStatus { kOk, kBadLength, kNotAReply };

// Nearest code of x clipped to [lo, hi], full scale 2^bits - 1.
uint32_t float_to_uint(double x, double lo, double hi, int bits);
double uint_to_float(uint32_t x, double lo, double hi, int bits);

EncodeResult encode_command(uint32_t can_id, const MitCommand& cmd, const MotorRange& range, can_frame& out);
void encode_special(uint32_t can_id, Special which, can_frame& out);
// Whether `f` is a special frame, and which.
bool is_special(const can_frame& f, Special& which);
DecodeStatus decode_command(const can_frame& f, const MotorRange& range, MitCommand& out);
// `length` 6, 7 or 8 (the layouts above); the frame goes to `master_id`.
void encode_reply(const MitReply& reply, const MotorRange& range, int length, uint32_t master_id, can_frame& out);
// Any of the three layouts; kBadLength for any other length. Does not look at the frame id.
DecodeStatus decode_reply(const can_frame& f, const MotorRange& range, MitReply& out);

}  // namespace cartpush::can
