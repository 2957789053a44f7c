#include "cartpush/riccati_qp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace cartpush::planning {

struct RiccatiQp::Kernel {
  virtual ~Kernel() = default;
  virtual QpResult solve(const QpData& data, double* z, double* zN, const QpOptions& opt) = 0;
};

namespace {

using Eigen::Dynamic;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kFractionToBoundary = 0.995;  // of the largest step that keeps t, lambda >= 0

// One stage's inequality sides in the QP being solved, each a row c' z >= l (an upper bound
// g' z <= u enters as -g' z >= -u, an infinite bound not at all): their slacks t, multipliers
// lambda, steps, and what an iteration derives from them. The arrays have room for every side
// of the stage; the first m are in use (the screening keeps the others out), so that a solve
// allocates nothing. Plain loops: m is a few dozen at most, and one pass does a formula's work.
struct Sides {
  int m = 0;
  Eigen::ArrayXd l, t, lam, dt, dlam, it, sig, r, w, target, cz, cdz;
  void resize(int capacity) {
    for (Eigen::ArrayXd* v : {&l, &t, &lam, &dt, &dlam, &it, &sig, &r, &w, &target, &cz, &cdz})
      *v = Eigen::ArrayXd::Zero(capacity);
    m = 0;
  }

  // Slacks from c' z (at least slack_min), multipliers mu0 / slack.
  void start(const QpOptions& opt) {
    for (int i = 0; i < m; ++i) {
      t[i] = std::max(cz[i] - l[i], opt.slack_min), lam[i] = opt.mu0 / t[i];
      dt[i] = dlam[i] = 0.0;
    }
  }
  // Adds sum t * lambda to `sum` and the largest slack residual |c' z - l - t| to `residual`.
  void measure(double& sum, double& residual) const {
    for (int i = 0; i < m; ++i) sum += t[i] * lam[i], residual = std::max(residual, std::abs(cz[i] - l[i] - t[i]));
  }
  // 1 / t and sigma = lambda / t once an iteration, so that the sweeps do not divide.
  void curvature() {
    for (int i = 0; i < m; ++i) it[i] = 1.0 / t[i], sig[i] = lam[i] * it[i];
  }
  // Newton's step in delta form: the slack's residual r = c' z - l - t and the complementarity
  // target t lambda = target (zero: the predictor) give dlambda = target / t - lambda - sigma dt
  // with dt = c' dz + r; w is what that adds to the stationarity residual, C' w.
  void weights(bool corrector) {
    for (int i = 0; i < m; ++i) {
      r[i] = cz[i] - l[i] - t[i];
      w[i] = lam[i] + sig[i] * r[i] - (corrector ? target[i] * it[i] : 0.0);
    }
  }
  // The slacks' and multipliers' steps that go with the step dz (cdz = C dz).
  void steps(bool corrector) {
    for (int i = 0; i < m; ++i) {
      dt[i] = cdz[i] + r[i];
      dlam[i] = -lam[i] - sig[i] * dt[i] + (corrector ? target[i] * it[i] : 0.0);
    }
  }
  // The largest a (at most `a`) that keeps t + a dt and lambda + a dlambda non-negative.
  void max_step(double& a) const {
    for (int i = 0; i < m; ++i) {
      if (t[i] + a * dt[i] < 0) a = -t[i] / dt[i];
      if (lam[i] + a * dlam[i] < 0) a = -lam[i] / dlam[i];
    }
  }
  double complementarity_after(double a) const {
    double sum = 0.0;
    for (int i = 0; i < m; ++i) sum += (t[i] + a * dt[i]) * (lam[i] + a * dlam[i]);
    return sum;
  }
  void set_targets(double sigma_mu) {
    for (int i = 0; i < m; ++i) target[i] = sigma_mu - dt[i] * dlam[i];
  }
  void step(double a) {
    for (int i = 0; i < m; ++i) {
      t[i] += a * dt[i], lam[i] += a * dlam[i];
      cz[i] += a * cdz[i];  // c' z at the new iterate, without another product
    }
  }
};

// The Cholesky factor L L' = R of the inputs' reduced Hessian (NU x NU, symmetric positive
// definite), and solves with it by plain substitution: Eigen's LLT goes through its general
// triangular-solve kernels, which cost more than the arithmetic at these sizes (a fifth of a
// QP's instructions at NU = 2).
template <int NU>
struct SmallCholesky {
  Eigen::Matrix<double, NU, NU> L;
  void compute(const Eigen::Matrix<double, NU, NU>& R) {
    const Eigen::Index n = R.rows();
    L.setZero(n, n);
    for (Eigen::Index j = 0; j < n; ++j) {
      double d = R(j, j);
      for (Eigen::Index k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
      L(j, j) = std::sqrt(d);
      for (Eigen::Index i = j + 1; i < n; ++i) {
        double v = R(i, j);
        for (Eigen::Index k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
        L(i, j) = v / L(j, j);
      }
    }
  }
  // X <- R^-1 X, column by column.
  template <class M>
  void solve_in_place(M& X) const {
    const Eigen::Index n = L.rows();
    for (Eigen::Index c = 0; c < X.cols(); ++c) {
      for (Eigen::Index i = 0; i < n; ++i) {  // L y = x
        double v = X(i, c);
        for (Eigen::Index k = 0; k < i; ++k) v -= L(i, k) * X(k, c);
        X(i, c) = v / L(i, i);
      }
      for (Eigen::Index i = n - 1; i >= 0; --i) {  // L' x = y
        double v = X(i, c);
        for (Eigen::Index k = i + 1; k < n; ++k) v -= L(k, i) * X(k, c);
        X(i, c) = v / L(i, i);
      }
    }
  }
};

// The iterations on matrices of NX states and NU inputs (Dynamic: any size).
template <int NX, int NU>
class Fixed final : public RiccatiQp::Kernel {
  static constexpr int NZ = (NX == Dynamic || NU == Dynamic) ? Dynamic : NX + NU;
  using MatXX = Eigen::Matrix<double, NX, NX>;
  using MatXU = Eigen::Matrix<double, NX, NU>;
  using MatUX = Eigen::Matrix<double, NU, NX>;
  using MatUU = Eigen::Matrix<double, NU, NU>;
  using MatZZ = Eigen::Matrix<double, NZ, NZ>;
  using MatGZ = Eigen::Matrix<double, Dynamic, NZ>;
  using MatGX = Eigen::Matrix<double, Dynamic, NX>;
  // The lower triangle of an NZ x NZ (or NX x NX) matrix, column by column, as a vector.
  static constexpr int tri(int n) { return n == Dynamic ? Dynamic : n * (n + 1) / 2; }
  using MatTZ = Eigen::Matrix<double, tri(NZ), Dynamic>;
  using MatTX = Eigen::Matrix<double, tri(NX), Dynamic>;
  using VecTZ = Eigen::Matrix<double, tri(NZ), 1>;
  using VecTX = Eigen::Matrix<double, tri(NX), 1>;
  using VecX = Eigen::Matrix<double, NX, 1>;
  using VecU = Eigen::Matrix<double, NU, 1>;
  using VecZ = Eigen::Matrix<double, NZ, 1>;

  // What every stage, the last one included, has of inequalities: the sides in the QP (C's
  // first sides.m rows), the outer products of C's rows (G' D G in every iteration), and which
  // of the data's sides (2 a row: lower, upper) are in, and which the verification forced in.
  template <class MatC, class MatT, class VecT>
  struct Inequalities {
    MatC C;
    MatT CC;  // column i: the lower triangle of c_i c_i', once a round
    VecT cdc;
    Sides sides;
    std::vector<char> in, forced;
    void resize(int rows, int nz) {
      C.setZero(2 * rows, nz), CC.setZero(nz * (nz + 1) / 2, 2 * rows), cdc.setZero(nz * (nz + 1) / 2);
      sides.resize(2 * rows);
      in.assign(2 * rows, 0), forced.assign(2 * rows, 0);
    }
  };
  struct Stage : Inequalities<MatGZ, MatTZ, VecTZ> {
    MatXX A, P, PA;
    MatXU B, PB;
    MatUX Sbar, K;
    MatUU Rbar;
    SmallCholesky<NU> chol;
    VecX b, p, Pbp, pi, pinew;  // pi_k: the costate of x_k (the multiplier of the dynamics that end in it)
    VecX rdyn;                   // A x + B u + b - x_next at the iterate
    VecZ rd;                     // the stationarity residual at the iterate
    VecU kff, rbar;
    MatZZ H, Ht;
    VecZ h, ht, z, znew;
  };
  struct Last : Inequalities<MatGX, MatTX, VecTX> {
    MatXX H, Ht, P;
    VecX h, ht, z, znew, p, pi, pinew, rd;
  };

 public:
  Fixed(int nx, int nu, const std::vector<int>& ng)
      : nx_(nx), nu_(nu), ng_(ng), row0_(ng.size(), 0), stages_(ng.size() - 1) {
    for (size_t k = 1; k < ng.size(); ++k) row0_[k] = row0_[k - 1] + ng[k - 1];
    const int nz = nx + nu;
    for (size_t k = 0; k < stages_.size(); ++k) {
      Stage& s = stages_[k];
      s.A.setZero(nx, nx), s.P.setZero(nx, nx), s.PA.setZero(nx, nx), s.B.setZero(nx, nu), s.PB.setZero(nx, nu);
      s.Sbar.setZero(nu, nx), s.K.setZero(nu, nx), s.Rbar.setZero(nu, nu);
      s.b.setZero(nx), s.p.setZero(nx), s.Pbp.setZero(nx), s.pi.setZero(nx), s.pinew.setZero(nx);
      s.rdyn.setZero(nx), s.kff.setZero(nu), s.rbar.setZero(nu);
      s.rd.setZero(nz), s.H.setZero(nz, nz), s.Ht.setZero(nz, nz), s.h.setZero(nz), s.ht.setZero(nz);
      s.z.setZero(nz), s.znew.setZero(nz);
      s.resize(ng[k], nz);
    }
    last_.H.setZero(nx, nx), last_.Ht.setZero(nx, nx), last_.P.setZero(nx, nx);
    last_.h.setZero(nx), last_.ht.setZero(nx), last_.z.setZero(nx), last_.znew.setZero(nx), last_.p.setZero(nx);
    last_.pi.setZero(nx), last_.pinew.setZero(nx), last_.rd.setZero(nx);
    last_.resize(ng.back(), nx);
  }

  // Solves on the sides the screening keeps; if the solution violates a side left out, solves
  // again with it in (a relaxation whose solution is feasible is the QP's solution).
  QpResult solve(const QpData& data, double* z, double* zN, const QpOptions& opt) override {
    for_rows([](auto& s) { std::fill(s.forced.begin(), s.forced.end(), 0); });
    QpResult result;
    int iterations = 0;
    for (int round = 1;; ++round) {
      // after kScreenRounds, every side: each round adds at least one, but there could be many
      load(data, round > kScreenRounds ? kInf : opt.screen);
      result = iterate(opt);
      iterations += result.iterations;
      result.rounds = round;
      if (!result.success || !left_out_violated(data)) break;
    }
    result.iterations = iterations;
    for_rows([&](auto& s) { result.sides += s.sides.m; });
    store(z, zN);
    return result;
  }

 private:
  static constexpr int kScreenRounds = 3;

  template <class F>
  void for_rows(F&& f) {
    for (Stage& s : stages_) f(s);
    f(last_);
  }

  QpResult iterate(const QpOptions& opt) {
    int sides = 0;
    for_rows([&](auto& s) {
      const int m = s.sides.m;
      s.sides.cz.head(m) = s.C.topRows(m) * s.z;
      s.sides.start(opt);
      s.pi.setZero();
      sides += m;
    });
    QpResult result;
    // The dynamics and stationarity are linear: a step of length a leaves (1 - a) of their
    // residuals, up to the Riccati's regularisation and rounding. So they are computed at the
    // start and scaled after each step, and computed again only to confirm an end.
    double linear = kkt_residual();
    bool exact = true;
    for (int it = 0;; ++it) {
      double sum = 0.0, slacks = 0.0;
      for_rows([&](auto& s) { s.sides.measure(sum, slacks); });
      const double mu = sides > 0 ? sum / sides : 0.0;
      bool done = mu < opt.tol && std::max(linear, slacks) < opt.tol;
      if ((done || it == opt.max_iter) && !exact) {
        linear = kkt_residual(), exact = true;
        done = mu < opt.tol && std::max(linear, slacks) < opt.tol;
      }
      if (done || it == opt.max_iter) {
        result.iterations = it, result.mu = mu, result.residual = std::max(linear, slacks);
        result.success = done;
        result.status = done ? "solved" : "max_iter";
        return result;
      }
      // the Newton system's curvature: H + C' diag(sigma) C
      for_rows([&](auto& s) {
        const int m = s.sides.m;
        s.sides.curvature();
        // C' D C = sum_i d_i c_i c_i': one matrix-vector product with the outer products
        // made once a round (C does not change between iterations, only D). Fewer
        // instructions than the dot products of C's columns or than GEMM, whose packing
        // costs more at these sizes.
        s.cdc.noalias() = s.CC.leftCols(m) * s.sides.sig.head(m).matrix();
        Eigen::Index t = 0;
        for (Eigen::Index j = 0; j < s.Ht.cols(); ++j)
          for (Eigen::Index i = j; i < s.Ht.rows(); ++i, ++t) s.Ht(i, j) = s.Ht(j, i) = s.H(i, j) + s.cdc[t];
      });
      factor(opt.reg);
      // predictor: complementarity to zero
      sweep(false);
      double a_aff = 1.0;
      for_rows([&](auto& s) { s.sides.max_step(a_aff); });
      double mu_aff = 0.0;
      for_rows([&](auto& s) { mu_aff += s.sides.complementarity_after(a_aff); });
      mu_aff = sides > 0 ? mu_aff / sides : 0.0;
      const double sigma = mu > 0 ? std::pow(mu_aff / mu, 3) : 0.0;
      // corrector: sigma mu, less the predictor's second-order term
      for_rows([&](auto& s) { s.sides.set_targets(sigma * mu); });
      sweep(true);
      double a = 1.0 / kFractionToBoundary;  // a full step if nothing is within 0.5 % of it
      for_rows([&](auto& s) { s.sides.max_step(a); });
      a = std::min(1.0, kFractionToBoundary * a);
      for_rows([&](auto& s) {
        s.z += a * s.znew;
        s.pi += a * s.pinew;
        s.sides.step(a);
        s.rd *= 1.0 - a;
      });
      for (Stage& s : stages_) s.rdyn *= 1.0 - a;
      linear *= 1.0 - a, exact = false;
    }
  }

  // The data, and the sides whose margin at the start (c' z - l) is below `screen` or that a
  // round before forced in, with the outer products of their rows.
  void load(const QpData& d, double screen) {
    using RowMajorXX = Eigen::Matrix<double, NX, NX, NX == 1 ? Eigen::ColMajor : Eigen::RowMajor>;
    using RowMajorXU = Eigen::Matrix<double, NX, NU, NU == 1 ? Eigen::ColMajor : Eigen::RowMajor>;
    using RowMajorZZ = Eigen::Matrix<double, NZ, NZ, Eigen::RowMajor>;
    const int nx = nx_, nu = nu_, nz = nx + nu;
    for (size_t k = 0; k < stages_.size(); ++k) {
      Stage& s = stages_[k];
      s.A = Eigen::Map<const RowMajorXX>(d.A + k * nx * nx, nx, nx);
      s.B = Eigen::Map<const RowMajorXU>(d.B + k * nx * nu, nx, nu);
      s.b = Eigen::Map<const VecX>(d.b + k * nx, nx);
      s.H = Eigen::Map<const RowMajorZZ>(d.H + k * nz * nz, nz, nz);
      s.h = Eigen::Map<const VecZ>(d.h + k * nz, nz);
      s.z = Eigen::Map<const VecZ>(d.z + k * nz, nz);
    }
    last_.H = Eigen::Map<const RowMajorXX>(d.HN, nx, nx);
    last_.h = Eigen::Map<const VecX>(d.hN, nx), last_.z = Eigen::Map<const VecX>(d.zN, nx);
    stages_[0].z.head(nx) = Eigen::Map<const VecX>(d.x0, nx);
    int k = 0;
    for_rows([&](auto& s) {
      const Rows rows = rows_of(d, k++);
      Sides& sides = s.sides;
      sides.m = 0;
      for (int r = 0; r < rows.n; ++r) {
        const auto g = row(rows, r, s.z);
        const double gz = g.dot(s.z);
        for (int upper = 0; upper < 2; ++upper) {
          const double bound = upper ? rows.ug[r] : rows.lg[r];
          const double margin = upper ? bound - gz : gz - bound;
          const int side = 2 * r + upper;
          s.in[side] = std::isfinite(bound) && (s.forced[side] || margin < screen);
          if (!s.in[side]) continue;
          const int i = sides.m++;
          if (upper)
            s.C.row(i) = -g.transpose();
          else
            s.C.row(i) = g.transpose();
          sides.l[i] = upper ? -bound : bound;
        }
      }
      const Eigen::Index n = s.C.cols();
      for (int i = 0; i < sides.m; ++i) {
        const auto c = s.C.row(i).transpose().eval();
        double* out = s.CC.col(i).data();
        for (Eigen::Index j = 0; j < n; ++j)
          for (Eigen::Index a = j; a < n; ++a) *out++ = c[a] * c[j];
      }
    });
  }

  // Stage k's inequality rows in the data (k = N: the last stage's).
  struct Rows {
    const double *G, *lg, *ug;
    int n;
  };
  Rows rows_of(const QpData& d, int k) const {
    if (k == static_cast<int>(stages_.size())) return {d.GN, d.lgN, d.ugN, ng_.back()};
    const int r0 = row0_[k], nz = nx_ + nu_;
    return {d.G + static_cast<std::ptrdiff_t>(r0) * nz, d.lg + r0, d.ug + r0, ng_[k]};
  }
  // Row r, as a vector of z's size (fixed, where z's is).
  template <class Vec>
  static Eigen::Map<const Vec> row(const Rows& rows, int r, const Vec& z) {
    return {rows.G + static_cast<std::ptrdiff_t>(r) * z.size(), z.size()};
  }

  // Whether the solution violates a side the screening left out; those it violates are forced in.
  bool left_out_violated(const QpData& d) {
    bool violated = false;
    int k = 0;
    for_rows([&](auto& s) {
      const Rows rows = rows_of(d, k++);
      for (int r = 0; r < rows.n; ++r) {
        if (s.in[2 * r] && s.in[2 * r + 1]) continue;
        const double gz = row(rows, r, s.z).dot(s.z);
        for (int upper = 0; upper < 2; ++upper) {
          const int side = 2 * r + upper;
          const bool bad = upper ? gz > rows.ug[r] : gz < rows.lg[r];  // false for an infinite bound
          if (!s.in[side] && bad) s.forced[side] = 1, violated = true;
        }
      }
    });
    return violated;
  }

  // The largest violation of the dynamics and of stationarity, H z + h - C' lambda +
  // (A' pi_{k+1} - pi_k, B' pi_{k+1}) = 0 (x_0 is fixed: not its row).
  double kkt_residual() {
    double r = 0.0;
    for (size_t k = 0; k < stages_.size(); ++k) {
      Stage& s = stages_[k];
      const bool end = k + 1 == stages_.size();
      const VecX x_next = end ? last_.z : VecX(stages_[k + 1].z.head(nx_));
      const VecX& pi_next = end ? last_.pi : stages_[k + 1].pi;
      s.rdyn = s.b - x_next;
      s.rdyn.noalias() += s.A * s.z.head(nx_);
      s.rdyn.noalias() += s.B * s.z.tail(nu_);
      r = std::max(r, s.rdyn.template lpNorm<Eigen::Infinity>());
      s.rd = s.h;
      s.rd.noalias() += s.H * s.z;
      s.rd.noalias() -= s.C.topRows(s.sides.m).transpose() * s.sides.lam.head(s.sides.m).matrix();
      s.rd.head(nx_).noalias() += s.A.transpose() * pi_next;
      s.rd.head(nx_) -= s.pi;
      s.rd.tail(nu_).noalias() += s.B.transpose() * pi_next;
      if (k == 0) s.rd.head(nx_).setZero();  // x_0 is fixed: its stationarity is not a condition
      r = std::max(r, s.rd.template lpNorm<Eigen::Infinity>());
    }
    last_.rd = last_.h;
    last_.rd.noalias() += last_.H * last_.z;
    last_.rd.noalias() -= last_.C.topRows(last_.sides.m).transpose() * last_.sides.lam.head(last_.sides.m).matrix();
    last_.rd -= last_.pi;
    return std::max(r, last_.rd.template lpNorm<Eigen::Infinity>());
  }

  void store(double* z, double* zN) const {
    const int nz = nx_ + nu_;
    for (size_t k = 0; k < stages_.size(); ++k) Eigen::Map<VecZ>(z + k * nz, nz) = stages_[k].z;
    Eigen::Map<VecX>(zN, nx_) = last_.z;
  }

  // P_k, K_k from the curvature Ht, last stage first.
  void factor(double reg) {
    const MatXX* P_next = &(last_.P = last_.Ht);
    for (int k = static_cast<int>(stages_.size()) - 1; k >= 0; --k) {
      Stage& s = stages_[k];
      s.PA.noalias() = *P_next * s.A;
      s.PB.noalias() = *P_next * s.B;
      s.Rbar = s.Ht.bottomRightCorner(nu_, nu_);
      s.Rbar.noalias() += s.B.transpose() * s.PB;
      s.Rbar.diagonal().array() += reg;
      s.Sbar = s.Ht.bottomLeftCorner(nu_, nx_);
      s.Sbar.noalias() += s.B.transpose() * s.PA;
      // Solves with the Cholesky factor, not an explicit inverse: Rbar's condition grows
      // with the barrier's curvature, and the random QPs of the tests stalled with one.
      s.chol.compute(s.Rbar);
      s.K = s.Sbar;
      s.chol.solve_in_place(s.K);
      s.K = -s.K;
      s.P = s.Ht.topLeftCorner(nx_, nx_);
      s.P.noalias() += s.A.transpose() * s.PA;
      s.P.noalias() += s.Sbar.transpose() * s.K;
      for (int i = 0; i < nx_; ++i)
        for (int j = 0; j < i; ++j) s.P(i, j) = s.P(j, i) = 0.5 * (s.P(i, j) + s.P(j, i));
      P_next = &s.P;
    }
  }

  // The LQ problem's solution for the linear terms of the complementarity targets (zero for
  // the predictor), then the slacks' and multipliers' steps that go with it.
  void sweep(bool corrector) {
    for_rows([&](auto& s) {
      const int m = s.sides.m;
      s.sides.weights(corrector);
      s.ht = s.rd;
      s.ht.noalias() += s.C.topRows(m).transpose() * s.sides.w.head(m).matrix();
    });
    last_.p = last_.ht;
    const VecX* p_next = &last_.p;
    const MatXX* P_next = &last_.P;
    for (int k = static_cast<int>(stages_.size()) - 1; k >= 0; --k) {
      Stage& s = stages_[k];
      s.Pbp = *p_next;
      s.Pbp.noalias() += *P_next * s.rdyn;
      s.rbar = s.ht.tail(nu_);
      s.rbar.noalias() += s.B.transpose() * s.Pbp;
      s.kff = s.rbar;
      s.chol.solve_in_place(s.kff);
      s.kff = -s.kff;
      s.p = s.ht.head(nx_);
      s.p.noalias() += s.A.transpose() * s.Pbp;
      s.p.noalias() += s.Sbar.transpose() * s.kff;
      p_next = &s.p, P_next = &s.P;
    }
    // forward: the steps dz (znew) and the costates' steps (pinew = P dx + p), dx_0 = 0
    stages_[0].znew.head(nx_).setZero();
    for (size_t k = 0; k < stages_.size(); ++k) {
      Stage& s = stages_[k];
      const VecX x = s.znew.head(nx_);
      const VecU u = s.K * x + s.kff;
      s.znew.tail(nu_) = u;
      VecX next = s.rdyn;
      next.noalias() += s.A * x;
      next.noalias() += s.B * u;
      if (k + 1 < stages_.size()) {
        Stage& t = stages_[k + 1];
        t.znew.head(nx_) = next;
        t.pinew = t.p;
        t.pinew.noalias() += t.P * next;
      } else {
        last_.znew = next;
        last_.pinew = last_.p;
        last_.pinew.noalias() += last_.P * next;
      }
    }
    for_rows([&](auto& s) {
      const int m = s.sides.m;
      s.sides.cdz.head(m).matrix().noalias() = s.C.topRows(m) * s.znew;
      s.sides.steps(corrector);
    });
  }

  int nx_, nu_;
  std::vector<int> ng_, row0_;  // the rows of each stage, and where stage k's start in G
  std::vector<Stage> stages_;
  Last last_;
};

std::unique_ptr<RiccatiQp::Kernel> make_kernel(int nx, int nu, const std::vector<int>& ng) {
  // the planners' sizes: unicycle (3, 2), truck-trailer (4, 2), leader-follower (5, 2), whole body (5, 4)
  if (nx == 3 && nu == 2) return std::make_unique<Fixed<3, 2>>(nx, nu, ng);
  if (nx == 4 && nu == 2) return std::make_unique<Fixed<4, 2>>(nx, nu, ng);
  if (nx == 5 && nu == 2) return std::make_unique<Fixed<5, 2>>(nx, nu, ng);
  if (nx == 5 && nu == 4) return std::make_unique<Fixed<5, 4>>(nx, nu, ng);
  return std::make_unique<Fixed<Dynamic, Dynamic>>(nx, nu, ng);
}

}  // namespace

RiccatiQp::RiccatiQp() = default;
RiccatiQp::~RiccatiQp() = default;
RiccatiQp::RiccatiQp(RiccatiQp&&) noexcept = default;
RiccatiQp& RiccatiQp::operator=(RiccatiQp&&) noexcept = default;

void RiccatiQp::resize(int nx, int nu, const std::vector<int>& ng) {
  if (nx < 1 || nu < 1) throw std::invalid_argument("nx and nu must be at least 1");
  if (ng.size() < 2) throw std::invalid_argument("ng must have N + 1 >= 2 entries");
  for (int g : ng)
    if (g < 0) throw std::invalid_argument("ng must be non-negative");
  nx_ = nx, nu_ = nu, ng_ = ng;
  kernel_ = make_kernel(nx, nu, ng);
}

QpResult RiccatiQp::solve(const QpData& data, double* z, double* zN, const QpOptions& options) {
  if (!kernel_) throw std::logic_error("RiccatiQp::solve before resize");
  return kernel_->solve(data, z, zN, options);
}

}  // namespace cartpush::planning
