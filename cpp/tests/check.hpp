// Minimal test harness for ctest: each CHECK failure prints where and why; the
// executable's exit status is the number of failed checks (0 = pass).
#pragma once

#include <cmath>
#include <cstdio>

namespace cartpush::test {
inline int& failures() {
  static int n = 0;
  return n;
}
inline int& checks() {
  static int n = 0;
  return n;
}
inline int finish(const char* name) {
  std::printf("%s: %d checks, %d failed\n", name, checks(), failures());
  return failures() == 0 ? 0 : 1;
}
}  // namespace cartpush::test

#define CHECK(cond)                                                            \
  do {                                                                         \
    ++cartpush::test::checks();                                                \
    if (!(cond)) {                                                             \
      ++cartpush::test::failures();                                            \
      std::printf("%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);     \
    }                                                                          \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                                   \
  do {                                                                                          \
    ++cartpush::test::checks();                                                                 \
    const double va_ = (a), vb_ = (b);                                                          \
    if (!(std::abs(va_ - vb_) <= (tol))) {                                                      \
      ++cartpush::test::failures();                                                             \
      std::printf("%s:%d: CHECK_NEAR failed: %s = %.12g, %s = %.12g, tol %.3g\n", __FILE__,     \
                  __LINE__, #a, va_, #b, vb_, static_cast<double>(tol));                        \
    }                                                                                           \
  } while (0)
