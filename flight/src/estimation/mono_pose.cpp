// Monocular pose of paper 001: see estimation/mono_pose.hpp and docs/monopose.md.
#include "stereonav/estimation/mono_pose.hpp"

#include <algorithm>
#include <Eigen/Cholesky>

#include "stereonav/math/krylov.hpp"

namespace stereonav {

namespace {
constexpr double kPi = 3.14159265358979323846;

template <typename S>
bool used(const bool* visible, std::size_t i) {
  return visible == nullptr || visible[i];
}

/// Rodrigues' formula exp([d x]) (rotation vector d [rad]), a proper rotation for any d.
template <typename S>
Mat3<S> exp_so3(const Vec3<S>& d) {
  const S a = d.norm();
  Mat3<S> K;
  K << S(0), -d(2), d(1), d(2), S(0), -d(0), -d(1), d(0), S(0);
  if (a < S(1e-12)) return Mat3<S>::Identity() + K;
  return Mat3<S>::Identity() + (std::sin(a) / a) * K + ((S(1) - std::cos(a)) / (a * a)) * (K * K);
}

/// Wrap an angle into (-pi, pi].
template <typename S>
S wrap_pi(S a) {
  const S two_pi = S(2 * kPi);
  a = std::fmod(a, two_pi);
  if (a > S(kPi)) a -= two_pi;
  if (a <= S(-kPi)) a += two_pi;
  return a;
}
}  // namespace

template <typename S>
Status mono_position_ls(const MonoCamera<S>& cam, const Mat3<S>& dcm_TC, const Vec3<S>* markers_T, const Vec2<S>* uv,
                        const bool* visible, std::size_t n, Vec3<S>& r_TC_C) {
  if (markers_T == nullptr || uv == nullptr) return Status::kInvalidArgument;
  if (n > cap::kMaxMarkers) return Status::kCapacityExceeded;
  // Rows divided by f so that the unknowns' columns are O(1): [u~/f, -1, 0] r = q_y - (u~/f) q_x.
  Mat3<S> N = Mat3<S>::Zero();
  Vec3<S> b = Vec3<S>::Zero();
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!used<S>(visible, i)) continue;
    const Vec3<S> q = dcm_TC.transpose() * markers_T[i];
    const S a = (uv[i](0) - cam.cx_px) / cam.focal_px, c = (uv[i](1) - cam.cy_px) / cam.focal_px;
    const Vec3<S> ru(a, S(-1), S(0)), rv(c, S(0), S(-1));
    const S bu = q(1) - a * q(0), bv = q(2) - c * q(0);
    N += ru * ru.transpose() + rv * rv.transpose();
    b += ru * bu + rv * bv;
    ++m;
  }
  if (m < 2) return Status::kTooFewPoints;
  // The depth column is weak at long range (a ~ target size / range): test its pivot.
  const Eigen::LDLT<Mat3<S>> ldlt(N);
  const auto d = ldlt.vectorD();
  const S dmax = d.cwiseAbs().maxCoeff();
  if (ldlt.info() != Eigen::Success || !(d.minCoeff() > S(1e-12) * dmax)) return Status::kDegenerate;
  const Vec3<S> r = ldlt.solve(b);
  if (!all_finite(r)) return Status::kDegenerate;
  r_TC_C = r;
  return Status::kOk;
}

template <typename S>
Status mono_position_eq6(const MonoCamera<S>& cam, const Mat3<S>& dcm_TC, const Vec3<S>& m_i, const Vec3<S>& m_j,
                         const Vec2<S>& uv_i, const Vec2<S>& uv_j, Vec3<S>& r_TC_C) {
  const S f = cam.focal_px;
  const Vec3<S> q1 = dcm_TC.transpose() * m_i, q2 = dcm_TC.transpose() * m_j;
  const S u1 = uv_i(0) - cam.cx_px, u2 = uv_j(0) - cam.cx_px;
  const S v1 = uv_i(1) - cam.cy_px, v2 = uv_j(1) - cam.cy_px;
  const S e = u2 - u1, ev = v2 - v1;  // the paper's e = X^2 - X^1 and eta_2 / f (up to the factor Y^2)
  if (!(std::abs(e) > S(1e-9) * f) || !(std::abs(ev) > S(1e-9) * f)) return Status::kDegenerate;
  // Depth: eliminate r_y between the two u equations (the paper's Z_c, with m, l, e).
  const S rx = (f * (q2(1) - q1(1)) - (u2 * q2(0) - u1 * q1(0))) / e;
  // Lateral: back into marker i's u equation (the paper's X_c, with g, l, eta_1).
  const S ry = u1 * (rx + q1(0)) / f - q1(1);
  // Vertical: eliminate the depth between the two v equations (the paper's Y_c, with d, l, eta_2).
  const S rz = (v1 * v2 * (q1(0) - q2(0)) - f * (v2 * q1(2) - v1 * q2(2))) / (f * ev);
  const Vec3<S> r(rx, ry, rz);
  if (!all_finite(r)) return Status::kDegenerate;
  r_TC_C = r;
  return Status::kOk;
}

template <typename S>
Status mono_misfit(const MonoCamera<S>& cam, const Mat3<S>& dcm_TC, const Vec3<S>& r_TC_C, const Vec3<S>* markers_T,
                   const Vec2<S>* uv, const bool* visible, std::size_t n, S min_depth_m, S& phi_px) {
  if (markers_T == nullptr || uv == nullptr) return Status::kInvalidArgument;
  if (n > cap::kMaxMarkers) return Status::kCapacityExceeded;
  S sum = S(0);
  for (std::size_t i = 0; i < n; ++i) {
    if (!used<S>(visible, i)) continue;
    Vec2<S> m;
    const Status s = project_mono(cam, Vec3<S>(r_TC_C + dcm_TC.transpose() * markers_T[i]), min_depth_m, m);
    if (!ok(s)) return s;
    sum += (uv[i] - m).squaredNorm();
  }
  phi_px = std::sqrt(sum);
  return Status::kOk;
}

template <typename S>
Status mono_predict(const RigidBodyParams<S>& params, const RigidBodyState<S>& state, S dt_s, std::uint32_t steps,
                    RigidBodyState<S>& next, Vec3<S>& krylov_prior_rad) {
  RigidBodyState<S> tmp;
  const Status s = propagate_rk4(params, state, dt_s, steps, tmp);
  if (!ok(s)) return s;
  next = tmp;
  krylov_prior_rad = krylov_from_dcm(tmp.dcm_TC);
  return Status::kOk;
}

// Farthest marker b from the first used a, then the largest distance of any marker from line ab,
// both relative to |ab|; the markers' own precision (1e-6) is the tolerance. Bounded by n.
template <typename S>
bool markers_span_a_plane(const Vec3<S>* m, const bool* used, std::size_t n) {
  std::size_t a = n;
  for (std::size_t i = 0; i < n && a == n; ++i)
    if (used == nullptr || used[i]) a = i;
  if (a == n) return false;
  Vec3<S> d = Vec3<S>::Zero();
  for (std::size_t i = 0; i < n; ++i)
    if ((used == nullptr || used[i]) && (m[i] - m[a]).squaredNorm() > d.squaredNorm()) d = m[i] - m[a];
  const S len = d.norm();
  if (!(len > S(0))) return false;
  const Vec3<S> u = d / len;
  S off = S(0);
  for (std::size_t i = 0; i < n; ++i)
    if (used == nullptr || used[i]) off = std::max(off, (m[i] - m[a]).cross(u).norm());
  return off > S(1e-6) * len;
}

template <typename S>
Status MonoPoseEstimator<S>::configure(const MonoCamera<S>& cam, const Vec3<S>* markers_T, std::size_t n,
                                       const MonoPoseConfig<S>& cfg) {
  // Every check comes before any assignment: a refused configuration keeps the previous one.
  Status s = cam.validate();
  if (!ok(s)) return s;
  s = cfg.validate();
  if (!ok(s)) return s;
  if (markers_T == nullptr) return Status::kInvalidArgument;
  if (n > cap::kMaxMarkers) return Status::kCapacityExceeded;
  if (n < 3) return Status::kTooFewPoints;
  for (std::size_t i = 0; i < n; ++i)
    if (!all_finite(markers_T[i])) return Status::kNonFinite;
  if (!markers_span_a_plane<S>(markers_T, nullptr, n)) return Status::kDegenerate;  // coincident or collinear
  for (std::size_t i = 0; i < n; ++i) markers_[i] = markers_T[i];
  cam_ = cam;
  cfg_ = cfg;
  n_ = n;
  rng_.reseed(cfg.seed);
  last_good_ = MonoPoseResult<S>();
  configured_ = true;
  return Status::kOk;
}

template <typename S>
Status MonoPoseEstimator<S>::position(const Mat3<S>& A, Vec3<S>& r) const {
  if (cfg_.position == MonoPositionMethod::kEq6) {
    if (!pair_ok_) return Status::kDegenerate;
    return mono_position_eq6(cam_, A, markers_[pair_i_], markers_[pair_j_], uv_[pair_i_], uv_[pair_j_], r);
  }
  return mono_position_ls(cam_, A, markers_, uv_, vis_, n_, r);
}

template <typename S>
S MonoPoseEstimator<S>::cost(const S* x) const {
  const S kInfeasible = S(1e30);
  const Mat3<S> A = dcm_from_krylov(x[0], x[1], x[2]);
  Vec3<S> r;
  if (!ok(position(A, r))) return kInfeasible;
  S phi = S(0);
  if (!ok(mono_misfit(cam_, A, r, markers_, uv_, vis_, n_, cfg_.min_depth_m, phi))) return kInfeasible;
  return phi;
}

template <typename S>
std::size_t MonoPoseEstimator<S>::refine(Mat3<S>& A, Vec3<S>& r, S& phi) const {
  // Levenberg-Marquardt on the reprojection residuals of eq 4 over (d, r): the body-to-camera
  // rotation R = A^T is perturbed as exp([d x]) R, so dp_i/dd = -[q_i x] with q_i = R m_i.
  S lambda = S(1e-3);
  std::size_t it = 0;
  for (it = 0; it < cap::kMaxRefineIterations; ++it) {
    Mat6<S> H = Mat6<S>::Zero();
    Vec6<S> g = Vec6<S>::Zero();
    const Mat3<S> R = A.transpose();
    for (std::size_t i = 0; i < n_; ++i) {
      if (!vis_[i]) continue;
      const Vec3<S> q = R * markers_[i];
      const Vec3<S> p = r + q;
      if (!(p(0) > cfg_.min_depth_m)) return it;
      const S ix = S(1) / p(0), f = cam_.focal_px;
      const Vec2<S> e(uv_[i](0) - (cam_.cx_px + f * p(1) * ix), uv_[i](1) - (cam_.cy_px + f * p(2) * ix));
      Eigen::Matrix<S, 2, 3> Jp;
      Jp << -f * p(1) * ix * ix, f * ix, S(0), -f * p(2) * ix * ix, S(0), f * ix;
      Mat3<S> Qx;
      Qx << S(0), -q(2), q(1), q(2), S(0), -q(0), -q(1), q(0), S(0);
      Eigen::Matrix<S, 2, 6> J;
      J.template leftCols<3>() = -Jp * Qx;
      J.template rightCols<3>() = Jp;
      H += J.transpose() * J;
      g += J.transpose() * e;
    }
    Mat6<S> Hd = H;
    for (int k = 0; k < 6; ++k) Hd(k, k) += lambda * (H(k, k) + S(1e-12));
    const Eigen::LDLT<Mat6<S>> ldlt(Hd);
    if (ldlt.info() != Eigen::Success) return it;
    const Vec6<S> dx = ldlt.solve(g);
    if (!all_finite(dx)) return it;
    const Mat3<S> R_new = exp_so3<S>(Vec3<S>(dx.template head<3>())) * R;
    const Vec3<S> r_new = r + dx.template tail<3>();
    S phi_new = S(0);
    const bool good = ok(mono_misfit(cam_, Mat3<S>(R_new.transpose()), r_new, markers_, uv_, vis_, n_,
                                     cfg_.min_depth_m, phi_new));
    if (good && phi_new <= phi) {
      const S gain = phi - phi_new;
      A = R_new.transpose();
      r = r_new;
      phi = phi_new;
      lambda = lambda * S(0.3) > S(1e-9) ? lambda * S(0.3) : S(1e-9);
      if (gain <= S(1e-7) * (phi + S(1e-6)) || dx.norm() < S(1e-10)) return it + 1;
    } else {
      lambda *= S(10);
      if (lambda > S(1e8)) return it + 1;
    }
  }
  return it;
}

template <typename S>
Status MonoPoseEstimator<S>::estimate(const Vec2<S>* uv, const bool* visible, const Vec3<S>* prior_krylov_rad,
                                      MonoPoseResult<S>& out) {
  out = MonoPoseResult<S>();
  auto fail = [&out](Status s) {
    out.status = s;
    return s;
  };
  if (!configured_) return fail(Status::kNotInitialised);
  if (uv == nullptr) return fail(Status::kInvalidArgument);
  std::size_t m = 0;
  for (std::size_t i = 0; i < n_; ++i) {
    vis_[i] = used<S>(visible, i);
    if (!vis_[i]) continue;
    if (!all_finite(uv[i])) return fail(Status::kNonFinite);
    if (std::abs(uv[i](0) - cam_.cx_px) > S(1e6) || std::abs(uv[i](1) - cam_.cy_px) > S(1e6))
      return fail(Status::kOutOfRange);
    uv_[i] = uv[i];
    ++m;
  }
  if (m < 3) return fail(Status::kTooFewPoints);
  if (!markers_span_a_plane<S>(markers_, vis_, n_)) return fail(Status::kDegenerate);  // visible ones on a line
  if (prior_krylov_rad != nullptr && !all_finite(*prior_krylov_rad)) return fail(Status::kNonFinite);
  // The eq 6 marker pair: the visible pair with the widest spread in both u and v.
  pair_ok_ = false;
  S best_spread = S(0);
  for (std::size_t i = 0; i < n_; ++i)
    for (std::size_t j = i + 1; j < n_; ++j) {
      if (!vis_[i] || !vis_[j]) continue;
      const S du = std::abs(uv_[i](0) - uv_[j](0)), dv = std::abs(uv_[i](1) - uv_[j](1));
      const S spread = du < dv ? du : dv;
      if (spread > best_spread) {
        best_spread = spread;
        pair_i_ = i;
        pair_j_ = j;
        pair_ok_ = true;
      }
    }
  // Search box (paper 001 step 2: the "confidence interval" of the angles).
  S lo[3], hi[3], seed[3];
  const bool with_prior = prior_krylov_rad != nullptr;
  if (with_prior) {
    for (int d = 0; d < 3; ++d) {
      seed[d] = (*prior_krylov_rad)(d);
      lo[d] = seed[d] - cfg_.prior_half_width_rad;
      hi[d] = seed[d] + cfg_.prior_half_width_rad;
    }
  } else {
    const S half_pi = S(kPi / 2), pi = S(kPi);
    lo[0] = -half_pi; hi[0] = half_pi;
    lo[1] = -pi; hi[1] = pi;
    lo[2] = -pi; hi[2] = pi;
  }
  DeConfig<S> de = cfg_.de;
  de.target_cost = cfg_.target_rms_px > S(0) ? cfg_.target_rms_px * std::sqrt(S(2) * static_cast<S>(m)) : S(-1);
  DeResult<S> res;
  const auto c = [this](const S* x) { return cost(x); };
  const Status ds = differential_evolution(de, 3, lo, hi, with_prior ? seed : nullptr, rng_, c, ws_, res);
  if (!ok(ds)) return fail(ds);
  out.generations = res.generations;
  out.evaluations = res.evaluations;
  out.used_prior = with_prior;
  out.markers_used = static_cast<std::uint32_t>(m);
  if (!(res.f < S(1e29))) return fail(Status::kDegenerate);  // no feasible attitude in the box
  Mat3<S> A = dcm_from_krylov(res.x[0], res.x[1], res.x[2]);
  out.cost_de_px = res.f;
  // Eq 6 and least squares at the DE attitude (both reported).
  out.eq6_ok = pair_ok_ && ok(mono_position_eq6(cam_, A, markers_[pair_i_], markers_[pair_j_], uv_[pair_i_],
                                                uv_[pair_j_], out.r_TC_C_eq6));
  if (!out.eq6_ok) out.r_TC_C_eq6.setZero();
  const Status ls = mono_position_ls(cam_, A, markers_, uv_, vis_, n_, out.r_TC_C_ls);
  if (!ok(ls)) out.r_TC_C_ls.setZero();
  Vec3<S> r;
  const Status ps = position(A, r);
  if (!ok(ps)) return fail(ps);
  S phi = res.f;
  if (cfg_.refine) out.refine_iterations = static_cast<std::uint32_t>(refine(A, r, phi));
  out.dcm_TC = A;
  out.krylov_rad = krylov_from_dcm(A);
  for (int d = 1; d < 3; ++d) out.krylov_rad(d) = wrap_pi(out.krylov_rad(d));
  out.r_TC_C = r;
  out.cost_px = phi;
  out.rms_px = phi / std::sqrt(S(2) * static_cast<S>(m));
  if (!all_finite(out.dcm_TC) || !all_finite(out.r_TC_C) || !is_finite(out.cost_px)) return fail(Status::kNonFinite);
  out.status = Status::kOk;
  last_good_ = out;
  return Status::kOk;
}

#define STEREONAV_MONO_INSTANTIATE(S)                                                                          \
  template Status mono_position_ls<S>(const MonoCamera<S>&, const Mat3<S>&, const Vec3<S>*, const Vec2<S>*,       \
                                      const bool*, std::size_t, Vec3<S>&);                                     \
  template Status mono_position_eq6<S>(const MonoCamera<S>&, const Mat3<S>&, const Vec3<S>&, const Vec3<S>&,      \
                                       const Vec2<S>&, const Vec2<S>&, Vec3<S>&);                              \
  template Status mono_misfit<S>(const MonoCamera<S>&, const Mat3<S>&, const Vec3<S>&, const Vec3<S>*,            \
                                 const Vec2<S>*, const bool*, std::size_t, S, S&);                             \
  template Status mono_predict<S>(const RigidBodyParams<S>&, const RigidBodyState<S>&, S, std::uint32_t,         \
                                  RigidBodyState<S>&, Vec3<S>&);                                                \
  template bool markers_span_a_plane<S>(const Vec3<S>*, const bool*, std::size_t);                              \
  template class MonoPoseEstimator<S>;

STEREONAV_MONO_INSTANTIATE(float)
STEREONAV_MONO_INSTANTIATE(double)
#undef STEREONAV_MONO_INSTANTIATE

}  // namespace stereonav
