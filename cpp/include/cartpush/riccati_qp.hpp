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
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

namespace cartpush::planning {

struct QpStage {
  Eigen::MatrixXd A, B;  // nx x nx, nx x nu (not on the last stage)
  Eigen::VectorXd b;
  Eigen::MatrixXd H;  // nz x nz (nz = nx + nu; nx on the last stage)
  Eigen::VectorXd h;
  Eigen::MatrixXd G;  // ng x nz
  Eigen::VectorXd lg, ug;
  Eigen::VectorXd z;  // in: where the iterations start; out: the solution
};

struct QpOptions {
  int max_iter = 50;
  double tol = 1e-7;        // on the mean complementarity and the slacks' residual
  double mu0 = 1.0;         // the multipliers start at mu0 / slack
  double slack_min = 1e-2;  // a slack starts at least this far from its bound
  double reg = 1e-9;        // added to the inputs' Hessian in the Riccati recursion
};

struct QpResult {
  bool success = false;
  int iterations = 0;
  double mu = 0.0;        // the mean complementarity at the end
  double residual = 0.0;  // the largest slack residual |G z - l - t| at the end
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
  QpStage& stage(int k) { return stages_[k]; }
  const QpStage& stage(int k) const { return stages_[k]; }

  // x0: the first state (fixed). The stages' data must be set; their z are the start and
  // receive the solution.
  QpResult solve(const Eigen::VectorXd& x0, const QpOptions& options = {});

  struct Kernel;  // the iterations, on matrices of the stage sizes (riccati_qp.cpp)

 private:
  int nx_ = 0, nu_ = 0;
  std::vector<int> ng_;
  std::vector<QpStage> stages_;
  std::unique_ptr<Kernel> kernel_;
};

}  // namespace cartpush::planning
