#include "cartpush/riccati_qp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace cartpush::planning {

struct RiccatiQp::Kernel {
  virtual ~Kernel() = default;
  virtual QpResult solve(std::vector<QpStage>& stages, const Eigen::VectorXd& x0, const QpOptions& opt) = 0;
};

namespace {

using Eigen::Dynamic;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kFractionToBoundary = 0.995;  // of the largest step that keeps t, lambda >= 0

// One stage's inequality rows: bounds, slacks t and multipliers lambda of each finite side,
// their steps, and what an iteration derives from them. A side with an infinite bound keeps
// t = 1, lambda = 0 and zero steps (its has_ mask is 0), so that every formula runs on whole
// arrays, branch-free, and such a side adds nothing: no curvature, no step limit.
struct Rows {
  Eigen::ArrayXd lg, ug, has_l, has_u, lo, up, tl, tu, ll, lu, dtl, dtu, dll, dlu;
  Eigen::ArrayXd itl, itu, sl, su, d, w, rl, ru, target_l, target_u;
  Eigen::VectorXd gz, gdz;
  void resize(int g) {
    for (Eigen::ArrayXd* v : {&lg, &ug, &has_l, &has_u, &lo, &up, &tl, &tu, &ll, &lu, &dtl, &dtu, &dll, &dlu, &itl,
                              &itu, &sl, &su, &d, &w, &rl, &ru, &target_l, &target_u})
      *v = Eigen::ArrayXd::Zero(g);
    gz = gdz = Eigen::VectorXd::Zero(g);
  }
  int size() const { return static_cast<int>(lg.size()); }

  // Slacks from G z (at least slack_min), multipliers mu0 / slack; the number of finite sides.
  int start(const QpOptions& opt) {
    has_l = lg.isFinite().cast<double>(), has_u = ug.isFinite().cast<double>();
    lo = (has_l > 0).select(lg, 0.0), up = (has_u > 0).select(ug, 0.0);  // finite stand-ins
    tl = (has_l > 0).select((gz.array() - lo).max(opt.slack_min), 1.0);
    tu = (has_u > 0).select((up - gz.array()).max(opt.slack_min), 1.0);
    ll = has_l * opt.mu0 / tl, lu = has_u * opt.mu0 / tu;
    dtl.setZero(), dtu.setZero(), dll.setZero(), dlu.setZero();
    return static_cast<int>(has_l.sum() + has_u.sum());
  }
  // Adds sum t * lambda to `sum` and the largest slack residual (gz = G z) to `residual`.
  void measure(double& sum, double& residual) const {
    if (size() == 0) return;
    sum += (tl * ll).sum() + (tu * lu).sum();
    residual = std::max(residual, (has_l * (gz.array() - lo - tl)).abs().maxCoeff());
    residual = std::max(residual, (has_u * (up - gz.array() - tu)).abs().maxCoeff());
  }
  // 1 / t and sigma = lambda / t once an iteration, so that the sweeps do not divide.
  void curvature() {
    itl = tl.inverse(), itu = tu.inverse();
    sl = ll * itl, su = lu * itu;
    d = sl + su;
  }
  // Newton's step in delta form: the slacks' residuals r_l = G z - l - t_l, r_u = u - G z - t_u
  // (gz = G z at the iterate), and the complementarity targets t lambda = target (zero: the
  // predictor) give dlambda = target / t - lambda - sigma dt with dt_l = G dz + r_l,
  // dt_u = r_u - G dz; w is what that adds to the stationarity residual, G' w.
  void weights(bool corrector) {
    rl = has_l * (gz.array() - lo - tl), ru = has_u * (up - gz.array() - tu);
    w = ll + sl * rl - lu - su * ru;
    if (corrector) w += target_u * itu - target_l * itl;
  }
  // The slacks' and multipliers' steps that go with the step dz (gdz = G dz).
  void steps(bool corrector) {
    dtl = has_l * (gdz.array() + rl), dtu = has_u * (ru - gdz.array());
    dll = -ll - sl * dtl, dlu = -lu - su * dtu;
    if (corrector) dll += target_l * itl, dlu += target_u * itu;
  }
  // The largest a (at most `a`) that keeps t + a dt and lambda + a dlambda non-negative.
  void max_step(double& a) const {
    if (size() == 0) return;
    for (const auto& [v, dv] : {std::pair{&tl, &dtl}, {&tu, &dtu}, {&ll, &dll}, {&lu, &dlu}}) {
      if ((*v + a * *dv).minCoeff() >= 0) continue;  // a whole-array test first: divisions are rare
      for (Eigen::Index i = 0; i < v->size(); ++i)
        if ((*v)[i] + a * (*dv)[i] < 0) a = -(*v)[i] / (*dv)[i];
    }
  }
  double complementarity_after(double a) const {
    return ((tl + a * dtl) * (ll + a * dll)).sum() + ((tu + a * dtu) * (lu + a * dlu)).sum();
  }
  void set_targets(double sigma_mu) {
    target_l = has_l * (sigma_mu - dtl * dll), target_u = has_u * (sigma_mu - dtu * dlu);
  }
  void step(double a) {
    tl += a * dtl, tu += a * dtu, ll += a * dll, lu += a * dlu;
    gz += a * gdz;  // G z at the new iterate, without another product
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

  struct Stage {
    MatXX A, P, PA;
    MatXU B, PB;
    MatUX Sbar, K;
    MatUU Rbar;
    Eigen::LLT<MatUU> chol;
    VecX b, p, Pbp, pi, pinew;  // pi_k: the costate of x_k (the multiplier of the dynamics that end in it)
    VecX rdyn;                   // A x + B u + b - x_next at the iterate
    VecZ rd;                     // the stationarity residual at the iterate
    VecU kff, rbar;
    MatZZ H, Ht;
    VecZ h, ht, z, znew;
    MatGZ G;
    MatTZ GG;  // column i: the lower triangle of g_i g_i' (g_i the i-th row of G), once a solve
    VecTZ gdg;
    Rows rows;
  };
  struct Last {
    MatXX H, Ht, P;
    VecX h, ht, z, znew, p, pi, pinew, rd;
    MatGX G;
    MatTX GG;
    VecTX gdg;
    Rows rows;
  };

 public:
  Fixed(int nx, int nu, const std::vector<int>& ng) : nx_(nx), nu_(nu), stages_(ng.size() - 1) {
    const int nz = nx + nu;
    for (size_t k = 0; k < stages_.size(); ++k) {
      Stage& s = stages_[k];
      s.A.setZero(nx, nx), s.P.setZero(nx, nx), s.PA.setZero(nx, nx), s.B.setZero(nx, nu), s.PB.setZero(nx, nu);
      s.Sbar.setZero(nu, nx), s.K.setZero(nu, nx), s.Rbar.setZero(nu, nu);
      if constexpr (NU == Dynamic) s.chol = Eigen::LLT<MatUU>(nu);
      s.b.setZero(nx), s.p.setZero(nx), s.Pbp.setZero(nx), s.pi.setZero(nx), s.pinew.setZero(nx);
      s.rdyn.setZero(nx), s.kff.setZero(nu), s.rbar.setZero(nu);
      s.rd.setZero(nz), s.H.setZero(nz, nz), s.Ht.setZero(nz, nz), s.h.setZero(nz), s.ht.setZero(nz);
      s.z.setZero(nz), s.znew.setZero(nz);
      s.G.setZero(ng[k], nz), s.GG.setZero(nz * (nz + 1) / 2, ng[k]), s.gdg.setZero(nz * (nz + 1) / 2);
      s.rows.resize(ng[k]);
    }
    last_.H.setZero(nx, nx), last_.Ht.setZero(nx, nx), last_.P.setZero(nx, nx);
    last_.h.setZero(nx), last_.ht.setZero(nx), last_.z.setZero(nx), last_.znew.setZero(nx), last_.p.setZero(nx);
    last_.pi.setZero(nx), last_.pinew.setZero(nx), last_.rd.setZero(nx);
    last_.G.setZero(ng.back(), nx), last_.GG.setZero(nx * (nx + 1) / 2, ng.back());
    last_.gdg.setZero(nx * (nx + 1) / 2);
    last_.rows.resize(ng.back());
  }

  QpResult solve(std::vector<QpStage>& data, const Eigen::VectorXd& x0, const QpOptions& opt) override {
    load(data, x0);
    int sides = 0;
    for_rows([&](auto& s) {
      s.rows.gz.noalias() = s.G * s.z;
      sides += s.rows.start(opt);
    });
    for_rows([&](auto& s) { s.pi.setZero(); });
    QpResult result;
    for (int it = 0;; ++it) {
      double sum = 0.0, residual = kkt_residual();
      for_rows([&](auto& s) { s.rows.measure(sum, residual); });
      const double mu = sides > 0 ? sum / sides : 0.0;
      result.iterations = it, result.mu = mu, result.residual = residual;
      if ((mu < opt.tol && residual < opt.tol) || it == opt.max_iter) {
        result.success = mu < opt.tol && residual < opt.tol;
        result.status = result.success ? "solved" : "max_iter";
        break;
      }
      // the Newton system's curvature: H + G' (sigma_l + sigma_u) G
      for_rows([&](auto& s) {
        s.rows.curvature();
        // G' D G = sum_i d_i g_i g_i': one matrix-vector product with the outer products
        // made once a solve (G does not change between iterations, only D). Fewer
        // instructions than the dot products of G's columns or than GEMM, whose packing
        // costs more at these sizes.
        s.gdg.noalias() = s.GG * s.rows.d.matrix();
        Eigen::Index t = 0;
        for (Eigen::Index j = 0; j < s.Ht.cols(); ++j)
          for (Eigen::Index i = j; i < s.Ht.rows(); ++i, ++t) s.Ht(i, j) = s.Ht(j, i) = s.H(i, j) + s.gdg[t];
      });
      factor(opt.reg);
      // predictor: complementarity to zero
      sweep(false);
      double a_aff = 1.0;
      for_rows([&](auto& s) { s.rows.max_step(a_aff); });
      double mu_aff = 0.0;
      for_rows([&](auto& s) { mu_aff += s.rows.complementarity_after(a_aff); });
      mu_aff = sides > 0 ? mu_aff / sides : 0.0;
      const double sigma = mu > 0 ? std::pow(mu_aff / mu, 3) : 0.0;
      // corrector: sigma mu, less the predictor's second-order term
      for_rows([&](auto& s) { s.rows.set_targets(sigma * mu); });
      sweep(true);
      double a = 1.0 / kFractionToBoundary;  // a full step if nothing is within 0.5 % of it
      for_rows([&](auto& s) { s.rows.max_step(a); });
      a = std::min(1.0, kFractionToBoundary * a);
      for_rows([&](auto& s) {
        s.z += a * s.znew;
        s.pi += a * s.pinew;
        s.rows.step(a);
      });
    }
    store(data);
    return result;
  }

 private:
  template <class F>
  void for_rows(F&& f) {
    for (Stage& s : stages_) f(s);
    f(last_);
  }

  void load(const std::vector<QpStage>& data, const Eigen::VectorXd& x0) {
    for (size_t k = 0; k < stages_.size(); ++k) {
      const QpStage& d = data[k];
      Stage& s = stages_[k];
      s.A = d.A, s.B = d.B, s.b = d.b, s.H = d.H, s.h = d.h, s.G = d.G, s.z = d.z;
      s.rows.lg = d.lg.array(), s.rows.ug = d.ug.array();
    }
    const QpStage& d = data.back();
    last_.H = d.H, last_.h = d.h, last_.G = d.G, last_.z = d.z, last_.rows.lg = d.lg.array(), last_.rows.ug = d.ug.array();
    stages_[0].z.head(nx_) = x0;
    for_rows([](auto& s) {  // the rows' outer products, for G' D G in every iteration
      const Eigen::Index n = s.G.cols();
      for (Eigen::Index r = 0; r < s.G.rows(); ++r) {
        const auto g = s.G.row(r).transpose().eval();
        double* out = s.GG.col(r).data();
        for (Eigen::Index j = 0; j < n; ++j)
          for (Eigen::Index i = j; i < n; ++i) *out++ = g[i] * g[j];
      }
    });
  }

  // The largest violation of the dynamics and of stationarity, H z + h + G'(lambda_u -
  // lambda_l) + (A' pi_{k+1} - pi_k, B' pi_{k+1}) = 0 (x_0 is fixed: not its row).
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
      s.rd.noalias() += s.G.transpose() * (s.rows.lu - s.rows.ll).matrix();
      s.rd.head(nx_).noalias() += s.A.transpose() * pi_next;
      s.rd.head(nx_) -= s.pi;
      s.rd.tail(nu_).noalias() += s.B.transpose() * pi_next;
      if (k == 0) s.rd.head(nx_).setZero();  // x_0 is fixed: its stationarity is not a condition
      r = std::max(r, s.rd.template lpNorm<Eigen::Infinity>());
    }
    last_.rd = last_.h;
    last_.rd.noalias() += last_.H * last_.z;
    last_.rd.noalias() += last_.G.transpose() * (last_.rows.lu - last_.rows.ll).matrix();
    last_.rd -= last_.pi;
    return std::max(r, last_.rd.template lpNorm<Eigen::Infinity>());
  }

  void store(std::vector<QpStage>& data) const {
    for (size_t k = 0; k < stages_.size(); ++k) data[k].z = stages_[k].z;
    data.back().z = last_.z;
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
      s.chol.solveInPlace(s.K);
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
      s.rows.weights(corrector);
      s.ht = s.rd;
      s.ht.noalias() += s.G.transpose() * s.rows.w.matrix();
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
      s.chol.solveInPlace(s.kff);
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
      s.rows.gdz.noalias() = s.G * s.znew;
      s.rows.steps(corrector);
    });
  }

  int nx_, nu_;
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
  const int n = static_cast<int>(ng.size()) - 1;
  stages_.assign(n + 1, QpStage{});
  for (int k = 0; k <= n; ++k) {
    QpStage& s = stages_[k];
    const bool last = k == n;
    const int z = last ? nx : nx + nu;
    s.A = Eigen::MatrixXd::Zero(last ? 0 : nx, last ? 0 : nx), s.B = Eigen::MatrixXd::Zero(last ? 0 : nx, last ? 0 : nu);
    s.b = Eigen::VectorXd::Zero(last ? 0 : nx);
    s.H = Eigen::MatrixXd::Identity(z, z), s.h = Eigen::VectorXd::Zero(z), s.G = Eigen::MatrixXd::Zero(ng[k], z);
    s.lg = Eigen::VectorXd::Constant(ng[k], -kInf), s.ug = Eigen::VectorXd::Constant(ng[k], kInf);
    s.z = Eigen::VectorXd::Zero(z);
  }
  kernel_ = make_kernel(nx, nu, ng);
}

QpResult RiccatiQp::solve(const Eigen::VectorXd& x0, const QpOptions& options) {
  if (!kernel_) throw std::logic_error("RiccatiQp::solve before resize");
  return kernel_->solve(stages_, x0, options);
}

}  // namespace cartpush::planning
