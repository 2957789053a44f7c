#include "cartpush/reeds_shepp.hpp"

#include <cmath>

namespace cartpush::planning {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kZero = 1e-9;  // a length this far below zero still counts as zero

double mod2pi(double x) {  // (-pi, pi]
  double v = std::abs(x) < 2.0 * kPi ? x : std::fmod(x, 2.0 * kPi);  // fmod is x itself there
  if (v < -kPi) v += 2.0 * kPi;
  else if (v > kPi) v -= 2.0 * kPi;
  return v;
}

void polar(double x, double y, double& r, double& theta) {
  r = std::hypot(x, y);
  theta = std::atan2(y, x);
}

// The goal (x, y, phi) in the start's frame, unit radius, in one of its symmetric forms, with
// what the formulas share: phi's sine and cosine, and the polar coordinates of the centres of
// the circles left and right of it (each formula below takes them from here, not again).
struct Goal {
  double x, y, phi, sphi, cphi;
  double r_left, t_left;              // polar(x - sin phi, y - 1 + cos phi)
  double xi, eta, r_right, t_right;   // xi = x + sin phi, eta = y - 1 - cos phi: polar(xi, eta)
};

Goal goal_of(double x, double y, double phi, double sphi, double cphi) {
  Goal q{x, y, phi, sphi, cphi, 0.0, 0.0, x + sphi, y - 1.0 - cphi, 0.0, 0.0};
  polar(x - sphi, y - 1.0 + cphi, q.r_left, q.t_left);
  polar(q.xi, q.eta, q.r_right, q.t_right);
  return q;
}

// The paper's formulas, numbered as there.
bool lp_sp_lp(const Goal& q, double& t, double& u, double& v) {  // 8.1
  u = q.r_left, t = q.t_left;
  if (t < -kZero) return false;
  v = mod2pi(q.phi - t);
  return v >= -kZero;
}

bool lp_sp_rp(const Goal& q, double& t, double& u, double& v) {  // 8.2
  const double u1 = q.r_right * q.r_right;
  if (u1 < 4.0) return false;
  u = std::sqrt(u1 - 4.0);
  t = mod2pi(q.t_right + std::atan2(2.0, u));
  v = mod2pi(t - q.phi);
  return t >= -kZero && v >= -kZero;
}

bool lp_rm_l(const Goal& q, double& t, double& u, double& v) {  // 8.3 / 8.4
  if (q.r_left > 4.0) return false;
  u = -2.0 * std::asin(0.25 * q.r_left);
  t = mod2pi(q.t_left + 0.5 * u + kPi);
  v = mod2pi(q.phi - t + u);
  return t >= -kZero && u <= kZero;
}

void tau_omega(double u, double v, double xi, double eta, double phi, double& tau, double& omega) {
  const double delta = mod2pi(u - v), a = std::sin(u) - std::sin(delta), b = std::cos(u) - std::cos(delta) - 1.0;
  const double t1 = std::atan2(eta * a - xi * b, xi * a + eta * b);
  const double t2 = 2.0 * (std::cos(delta) - std::cos(v) - std::cos(u)) + 3.0;
  tau = t2 < 0 ? mod2pi(t1 + kPi) : mod2pi(t1);
  omega = mod2pi(tau - u + v - phi);
}

bool lp_rup_lum_rm(const Goal& q, double& t, double& u, double& v) {  // 8.7
  const double rho = 0.25 * (2.0 + q.r_right);
  if (rho > 1.0) return false;
  u = std::acos(rho);
  tau_omega(u, -u, q.xi, q.eta, q.phi, t, v);
  return t >= -kZero && v <= kZero;
}

bool lp_rum_lum_rp(const Goal& q, double& t, double& u, double& v) {  // 8.8
  const double rho = (20.0 - q.xi * q.xi - q.eta * q.eta) / 16.0;
  if (rho < 0.0 || rho > 1.0) return false;
  u = -std::acos(rho);
  if (u < -0.5 * kPi) return false;
  tau_omega(u, u, q.xi, q.eta, q.phi, t, v);
  return t >= -kZero && v >= -kZero;
}

bool lp_rm_sm_lm(const Goal& q, double& t, double& u, double& v) {  // 8.9
  const double rho = q.r_left;
  if (rho < 2.0) return false;
  const double r = std::sqrt(rho * rho - 4.0);
  u = 2.0 - r;
  t = mod2pi(q.t_left + std::atan2(r, -2.0));
  v = mod2pi(q.phi - 0.5 * kPi - t);
  return t >= -kZero && u <= kZero && v <= kZero;
}

bool lp_rm_sm_rm(const Goal& q, double& t, double& u, double& v) {  // 8.10
  const double rho = q.r_right;  // of (-eta, xi): the same length
  if (rho < 2.0) return false;
  t = std::atan2(q.xi, -q.eta);
  u = 2.0 - rho;
  v = mod2pi(t + 0.5 * kPi - q.phi);
  return t >= -kZero && u <= kZero && v <= kZero;
}

bool lp_rm_s_lm_rp(const Goal& q, double& t, double& u, double& v) {  // 8.11
  const double rho = q.r_right;
  if (rho < 2.0) return false;
  u = 4.0 - std::sqrt(rho * rho - 4.0);
  if (u > kZero) return false;
  t = mod2pi(std::atan2((4.0 - u) * q.xi - 2.0 * q.eta, -2.0 * q.xi + (u - 4.0) * q.eta));
  v = mod2pi(t - q.phi);
  return t >= -kZero && v >= -kZero;
}

constexpr int L = 1, R = -1, S = 0;

// A word of at most five segments, fixed in size: the search offers some fifty candidates a
// call (it is the global search's analytic expansion, tried every few expansions), none of
// which need allocate.
struct Word {
  int n;
  int turn[5];
};
struct Lengths {
  double of[5];
};

// Integrates unit-radius segments from the origin (heading 0).
std::array<double, 3> drive(const Word& word, const Lengths& lengths) {
  double x = 0.0, y = 0.0, th = 0.0;
  for (int i = 0; i < word.n; ++i) {
    const double length = lengths.of[i];
    if (word.turn[i] == 0) {
      x += length * std::cos(th), y += length * std::sin(th);
    } else {
      const double k = word.turn[i], th1 = th + k * length;
      x += (std::sin(th1) - std::sin(th)) / k, y -= (std::cos(th1) - std::cos(th)) / k;
      th = th1;
    }
  }
  return {x, y, th};
}

struct Search {
  double x, y, phi;
  double sin_phi, cos_phi;
  RsPath best;
  // A candidate word and lengths: kept if it is shorter and (integrated) ends at the goal.
  void offer(const Word& word, const Lengths& lengths) {
    double total = 0.0;
    for (int i = 0; i < word.n; ++i) total += std::abs(lengths.of[i]);
    if (best.found && total >= best.length) return;
    const auto end = drive(word, lengths);
    if (std::hypot(end[0] - x, end[1] - y) > 1e-6 || std::abs(mod2pi(end[2] - phi)) > 1e-6) return;
    best.segments.clear();
    for (int i = 0; i < word.n; ++i) best.segments.push_back({word.turn[i], lengths.of[i]});
    best.length = total, best.found = true;
  }
};

using Formula = bool (*)(const Goal&, double&, double&, double&);

// A formula's four symmetric forms: as it is; time-flipped (every length negated); reflected
// (left and right swapped); both. `forms`: the goal in those forms (forms_of); `lengths(t, u, v,
// sign)` gives the word's segment lengths from the formula's t, u, v.
template <class LengthsOf>
void symmetric(Search& s, const std::array<Goal, 4>& forms, Formula formula, const Word& word, LengthsOf lengths) {
  Word mirrored = word;
  for (int i = 0; i < word.n; ++i) mirrored.turn[i] = -word.turn[i];
  double t, u, v;
  if (formula(forms[0], t, u, v)) s.offer(word, lengths(t, u, v, 1.0));
  if (formula(forms[1], t, u, v)) s.offer(word, lengths(t, u, v, -1.0));
  if (formula(forms[2], t, u, v)) s.offer(mirrored, lengths(t, u, v, 1.0));
  if (formula(forms[3], t, u, v)) s.offer(mirrored, lengths(t, u, v, -1.0));
}

// The goal at (x, y, phi) in the four forms (phi's sine and cosine taken once: sine is odd and
// cosine even, exactly).
std::array<Goal, 4> forms_of(double x, double y, double phi, double sp, double cp) {
  return {goal_of(x, y, phi, sp, cp), goal_of(-x, y, -phi, -sp, cp), goal_of(x, -y, -phi, -sp, cp),
          goal_of(-x, -y, phi, sp, cp)};
}

void all_families(Search& s) {
  const double x = s.x, y = s.y, phi = s.phi, h = 0.5 * kPi;
  // the goal seen from the start driven backwards: the backward forms of CCC and CCSC
  const double xb = x * s.cos_phi + y * s.sin_phi, yb = x * s.sin_phi - y * s.cos_phi;
  const auto ahead = forms_of(x, y, phi, s.sin_phi, s.cos_phi), behind = forms_of(xb, yb, phi, s.sin_phi, s.cos_phi);
  auto tuv = [](double t, double u, double v, double g) { return Lengths{{g * t, g * u, g * v}}; };
  auto vut = [](double t, double u, double v, double g) { return Lengths{{g * v, g * u, g * t}}; };
  // CSC
  symmetric(s, ahead, lp_sp_lp, {3, {L, S, L}}, tuv);
  symmetric(s, ahead, lp_sp_rp, {3, {L, S, R}}, tuv);
  // CCC
  symmetric(s, ahead, lp_rm_l, {3, {L, R, L}}, tuv);
  symmetric(s, behind, lp_rm_l, {3, {L, R, L}}, vut);
  // CCCC
  symmetric(s, ahead, lp_rup_lum_rm, {4, {L, R, L, R}}, [](double t, double u, double v, double g) {
    return Lengths{{g * t, g * u, -g * u, g * v}};
  });
  symmetric(s, ahead, lp_rum_lum_rp, {4, {L, R, L, R}}, [](double t, double u, double v, double g) {
    return Lengths{{g * t, g * u, g * u, g * v}};
  });
  // CCSC and its backward form CSCC
  auto ccsc = [h](double t, double u, double v, double g) { return Lengths{{g * t, -g * h, g * u, g * v}}; };
  auto cscc = [h](double t, double u, double v, double g) { return Lengths{{g * v, g * u, -g * h, g * t}}; };
  symmetric(s, ahead, lp_rm_sm_lm, {4, {L, R, S, L}}, ccsc);
  symmetric(s, ahead, lp_rm_sm_rm, {4, {L, R, S, R}}, ccsc);
  symmetric(s, behind, lp_rm_sm_lm, {4, {L, S, R, L}}, cscc);
  symmetric(s, behind, lp_rm_sm_rm, {4, {R, S, R, L}}, cscc);
  // CCSCC
  symmetric(s, ahead, lp_rm_s_lm_rp, {5, {L, R, S, L, R}}, [h](double t, double u, double v, double g) {
    return Lengths{{g * t, -g * h, g * u, -g * h, g * v}};
  });
}

}  // namespace

RsPath reeds_shepp(const std::array<double, 3>& a, const std::array<double, 3>& b, double radius) {
  const double dx = b[0] - a[0], dy = b[1] - a[1], c = std::cos(a[2]), s = std::sin(a[2]);
  const double phi = mod2pi(b[2] - a[2]);
  Search search{(c * dx + s * dy) / radius, (-s * dx + c * dy) / radius, phi, std::sin(phi), std::cos(phi), {}};
  all_families(search);
  RsPath out = std::move(search.best);
  for (RsSegment& seg : out.segments) seg.length *= radius;
  out.length *= radius;
  return out;
}

}  // namespace cartpush::planning
