// An interior-point solver for the optimal-control QP that one real-time iteration of LF-MPC
// (or any of the planners) poses: per stage k = 0..N-1, z_k = (x_k, u_k), and z_N = x_N,
//
//   min  sum_k 1/2 z_k' H_k z_k + h_k' z_k
//   s.t. x_{k+1} = A_k x_k + B_k u_k + b_k,   x_0 given,
//        lg_k <= G_k z_k <= ug_k              (either side may be infinite, not both equal)
//
// Mehrotra's predictor-corrector on the slacks of the inequalities. Each Newton system is an
// equality-constrained LQ problem in the new iterate (the slacks and multipliers eliminated
// row by row), solved by one Riccati factorisation and two sweeps (predictor, corrector): the
// work is O(N). Every stage has the same nx and nu; the planners' sizes run on fixed-size
// matrices (the others on dynamic ones), and every buffer is allocated in `resize`.
//
// Each finite side of a row is one inequality of the solve (an upper bound enters as
// -g' z >= -u). With `QpOptions::screen`, a side far from its bound at the start stays out
// of the solve; the solution is checked against it and the QP solved again with it in if
// violated, so the answer is the whole QP's (a relaxation's solution that is feasible is
// optimal). The planners' CBF rows are mostly far from active: this is most of their cost.
#pragma once

#include <Eigen/Dense>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace cartpush::planning {

// One QP's data where the caller keeps it, read in place (no copy): every stage's blocks
// stacked and row-major, as numpy's C order lays out (N, rows, cols) arrays.
struct QpData {
  const double* x0;        // nx: the first state (fixed)
  const double *A, *B;     // (N, nx, nx), (N, nx, nu)
  const double* b;         // (N, nx)
  const double *H, *h;     // (N, nz, nz), (N, nz): nz = nx + nu
  const double *HN, *hN;   // (nx, nx), (nx): the last stage
  const double* G;         // (ng[0] + ... + ng[N-1], nz): stage k's rows after stage k-1's
  const double *lg, *ug;   // (the same rows): -inf, +inf where a side is absent
  const double* GN;        // (ng[N], nx)
  const double *lgN, *ugN;
  const double *z, *zN;    // (N, nz), (nx): where the iterations start (z's first x is x0's)
};

struct QpOptions {
  int max_iter = 50;
  double tol = 1e-7;        // on the mean complementarity and the slacks' residual
  double mu0 = 1.0;         // the multipliers start at mu0 / slack
  double slack_min = 1e-2;  // a slack starts at least this far from its bound
  double reg = 1e-9;        // added to the inputs' Hessian in the Riccati recursion
  // A side of an inequality enters the QP only if its margin at the start (g' z - l, or
  // u - g' z) is below this; the others are checked at the solution, and those it violates
  // are added and the QP solved again. Infinite: every side from the start.
  double screen = std::numeric_limits<double>::infinity();
};

struct QpResult {
  bool success = false;
  int iterations = 0;
  double mu = 0.0;        // the mean complementarity at the end
  double residual = 0.0;  // the largest slack residual |G z - l - t| at the end
  int rounds = 0;         // solves: 1, and one more each time the solution violated a side left out
  int sides = 0;          // the inequality sides in the last solve's QP
  std::string status;
};

class RiccatiQp {
 public:
  RiccatiQp();
  ~RiccatiQp();
  RiccatiQp(RiccatiQp&&) noexcept;
  RiccatiQp& operator=(RiccatiQp&&) noexcept;

  // N stages of nx states and nu inputs and the last one; ng: N + 1 inequality counts.
  void resize(int nx, int nu, const std::vector<int>& ng);
  int horizon() const { return static_cast<int>(ng_.size()) - 1; }
  int nx() const { return nx_; }
  int nu() const { return nu_; }
  const std::vector<int>& ng() const { return ng_; }

  // The solution into z (N, nz) and zN (nx), row-major; they may be the data's start.
  QpResult solve(const QpData& data, double* z, double* zN, const QpOptions& options = {});

  struct Kernel;  // the iterations, on matrices of the stage sizes (riccati_qp.cpp)

 private:
  int nx_ = 0, nu_ = 0;
  std::vector<int> ng_;
  std::unique_ptr<Kernel> kernel_;
};

}  // namespace cartpush::planning
