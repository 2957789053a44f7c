// Building blocks of the disturbance-rejection controller (paper: "Robust Adaptive
// Controller"): Han's fal and fhan, the tracking differentiator, and the extended state
// observers: the Geometric Observer (GOB) on SO(2) and the linear ESO (LESO).
#pragma once

#include <cmath>

namespace cartpush {

// fal(e, sigma, delta) = e / delta^(1 - sigma) for |e| < delta, |e|^sigma sign(e) otherwise.
inline double fal(double e, double sigma, double delta) {
  if (std::abs(e) < delta) return e / std::pow(delta, 1.0 - sigma);
  return std::copysign(std::pow(std::abs(e), sigma), e);
}

// Han's time-optimal synthesis function fhan(x1, x2, r, h) in the discrete form of
// J. Han, "From PID to Active Disturbance Rejection Control", IEEE TIE 56(3), 2009, eq. (13):
// the acceleration (bounded by r) that brings (x1, x2) to the origin fastest for step h.
inline double fhan(double x1, double x2, double r, double h) {
  const double d = r * h * h;
  const double a0 = h * x2;
  const double y = x1 + a0;
  const double a1 = std::sqrt(d * (d + 8.0 * std::abs(y)));
  const double a2 = a0 + std::copysign(1.0, y) * (a1 - d) / 2.0;
  const double sy = (std::copysign(1.0, y + d) - std::copysign(1.0, y - d)) / 2.0;
  const double a = (a0 + y - a2) * sy + a2;
  const double sa = (std::copysign(1.0, a + d) - std::copysign(1.0, a - d)) / 2.0;
  return -r * (a / d - std::copysign(1.0, a)) * sa - r * std::copysign(1.0, a);
}

// Tracking differentiator of one channel: z1 follows the reference v without overshoot,
// reaching a step in finite time with |z2'| <= r; z2 is the smoothed reference rate.
struct TrackingDifferentiator {
  double r = 10.0;  // acceleration bound of the smoothed reference
  double z1 = 0.0, z2 = 0.0;

  void reset(double value) { z1 = value, z2 = 0.0; }
  void step(double v, double dt) {
    const double u = fhan(z1 - v, z2, r, dt);
    z1 += dt * z2;
    z2 += dt * u;
  }
};

// One channel of an extended state observer for z'' = b u + xi:
// states (z_hat, w_hat, d_hat), d_hat the total disturbance. Geometric mode is the GOB:
// error e = sin(z - z_hat), z_hat kept on (-pi, pi] (SO(2)), so nothing jumps when z wraps.
// Linear mode is the LESO: e = z - z_hat (use sigma = 1 for a linear observer).
struct ExtendedStateObserver {
  bool geometric = true;
  double l1 = 12.0, l2 = 48.0, l3 = 60.0;
  double sigma1 = 0.2, delta1 = 0.5, sigma2 = 0.2, delta2 = 0.5, sigma3 = 0.5, delta3 = 0.7;
  double b = 1.0;
  double xi_min = -3.0, xi_max = 3.0;
  double z_hat = 0.0, w_hat = 0.0, d_hat = 0.0;

  void reset(double z, double w) { z_hat = z, w_hat = w, d_hat = 0.0; }
  double error(double z) const { return geometric ? std::sin(z - z_hat) : z - z_hat; }
  // Han's discrete ESO: z is measured at the time of the current estimate, u is the input
  // applied over the coming step (computed from this estimate); predicts one step ahead.
  void step(double z, double u, double dt) {
    const double e = error(z);
    const double z_next = z_hat + dt * (w_hat + l1 * fal(e, sigma1, delta1));
    w_hat += dt * (b * u + l2 * fal(e, sigma2, delta2) + d_hat);
    d_hat += dt * l3 * fal(e, sigma3, delta3);
    z_hat = geometric ? std::remainder(z_next, 2.0 * 3.14159265358979323846) : z_next;
  }
  // The feed-forward estimate xi_hat = clip(d_hat, xi_min, xi_max).
  double xi() const { return std::fmin(xi_max, std::fmax(xi_min, d_hat)); }
};

}  // namespace cartpush
