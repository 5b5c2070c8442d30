// Relative-navigation filter of paper 002 (two-step Kalman filter, slips corrected). See the header
// and docs/filter.md for the model and the derivations.
#include "stereonav/filter/relative_nav_filter.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

#include "stereonav/dynamics/relative_dynamics.hpp"
#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/geometry/triangulation.hpp"

namespace stereonav {

namespace {

template <typename S>
bool positive(S v) {
  return v > S(0) && is_finite(v);
}

/// True when dcm is a rotation matrix to within the scalar's precision (orthonormal, det +1).
template <typename S>
bool is_rotation(const Mat3<S>& dcm) {
  if (!all_finite(dcm)) return false;
  const S tol = sizeof(S) == sizeof(float) ? S(1e-4) : S(1e-9);
  return (dcm * dcm.transpose() - Mat3<S>::Identity()).cwiseAbs().maxCoeff() <= tol && dcm.determinant() > S(0);
}

/// Symmetric positive definite (Cholesky succeeds) and finite.
template <typename S, int N>
bool is_spd(const Eigen::Matrix<S, N, N>& M) {
  if (!all_finite(M)) return false;
  Eigen::LLT<Eigen::Matrix<S, N, N>> llt(M);
  return llt.info() == Eigen::Success;
}

}  // namespace

template <typename S>
Status RelativeNavConfig<S>::validate() const {
  const Status c = camera.validate();
  if (!ok(c)) return c;
  if (!positive(pixel_sigma_px) || !positive(match_sigma_px) || !positive(mu) || !positive(max_substep_s) ||
      !positive(gate_bearing_chi2) || !positive(gate_depth_chi2) || !positive(gate_stereo_chi2))
    return Status::kInvalidArgument;
  if (!(accel_psd >= S(0)) || !is_finite(accel_psd) || !all_finite(r_camera_C)) return Status::kInvalidArgument;
  if (!positive(max_depth_rel_sigma)) return Status::kInvalidArgument;
  if (bearing_iterations < 1 || bearing_iterations > cap::kMaxFilterIterations) return Status::kInvalidArgument;
  if (dynamics != RelativeDynamics::kLinearEq4 && dynamics != RelativeDynamics::kTwoBody &&
      dynamics != RelativeDynamics::kTwoBodyJ2)
    return Status::kInvalidArgument;
  if (!(j2 >= S(0)) || !is_finite(j2) || !positive(r_earth_m)) return Status::kInvalidArgument;
  if (stereo_model != StereoModel::kDecorrelated && stereo_model != StereoModel::kIndependent &&
      stereo_model != StereoModel::kDisparity)
    return Status::kInvalidArgument;
  return Status::kOk;
}

template <typename S>
Status RelativeNavFilter<S>::configure(const RelativeNavConfig<S>& cfg) {
  const Status s = cfg.validate();
  if (!ok(s)) return s;
  cfg_ = cfg;
  configured_ = true;
  initialised_ = false;
  info_ = RelativeNavInfo<S>();
  return Status::kOk;
}

template <typename S>
Status RelativeNavFilter<S>::initialise(const Vec6S& x0, const Mat6S& P0, const Vec3<S>& r_chief_N,
                                        const Vec3<S>& v_chief_N, const Mat3<S>& dcm_CN) {
  if (!configured_) return Status::kNotInitialised;
  if (!all_finite(x0) || !all_finite(P0) || !all_finite(r_chief_N) || !all_finite(v_chief_N)) return Status::kNonFinite;
  if (!((P0 - P0.transpose()).cwiseAbs().maxCoeff() <= S(1e-6) * P0.cwiseAbs().maxCoeff())) return Status::kInvalidArgument;
  // Symmetrised as P0/2 + P0^T/2, not (P0 + P0^T)/2: the sum of two entries near the largest
  // double overflows to Inf (a libFuzzer finding). The matrix kept is the one checked.
  const Mat6S P_sym = P0 * S(0.5) + P0.transpose() * S(0.5);
  if (!is_spd<S, 6>(P_sym)) return Status::kNotPositiveDefinite;
  if (!(r_chief_N.norm() > S(0)) || !is_rotation(dcm_CN)) return Status::kInvalidArgument;
  x_ = x0;
  P_ = P_sym;
  rc_ = r_chief_N;
  vc_ = v_chief_N;
  dcm_CN_ = dcm_CN;
  info_ = RelativeNavInfo<S>();
  epoch_bearing_ = false;
  bearing_reject_run_ = 0;
  stereo_reject_run_ = 0;
  initialised_ = true;
  return Status::kOk;
}

template <typename S>
Status RelativeNavFilter<S>::set_chief(const Vec3<S>& r_chief_N, const Vec3<S>& v_chief_N) {
  if (!initialised_) return Status::kNotInitialised;
  if (!all_finite(r_chief_N) || !all_finite(v_chief_N)) return Status::kNonFinite;
  if (!(r_chief_N.norm() > S(0))) return Status::kInvalidArgument;
  rc_ = r_chief_N;
  vc_ = v_chief_N;
  return Status::kOk;
}

template <typename S>
Status RelativeNavFilter<S>::set_attitude(const Mat3<S>& dcm_CN) {
  if (!initialised_) return Status::kNotInitialised;
  if (!all_finite(dcm_CN)) return Status::kNonFinite;
  if (!is_rotation(dcm_CN)) return Status::kInvalidArgument;
  dcm_CN_ = dcm_CN;
  return Status::kOk;
}

template <typename S>
void RelativeNavFilter<S>::discrete_model(const Vec3<S>& r_chief_N, S mu, S dt, S q, Mat6S& Phi, Mat6S& Q) {
  Phi = relative_transition(r_chief_N, mu, dt);    // paper 002 eq 4, closed form
  Q = relative_process_noise(r_chief_N, mu, dt, q);  // Van Loan's integral, series in G dt^2
}

// Time update: Phi x, Phi P Phi^T + Q per substep, G at the chief's midpoint (paper 002 section 3.3
// step (2), "state estimation"), the chief carried along its two-body orbit by RK4.
template <typename S>
Status RelativeNavFilter<S>::predict(S dt_s) {
  if (!initialised_) return info_.last_predict = Status::kNotInitialised;
  if (!is_finite(dt_s) || !(dt_s > S(0))) return info_.last_predict = Status::kBadTime;
  const S nsub_real = std::ceil(dt_s / cfg_.max_substep_s);
  if (!(nsub_real <= S(cap::kMaxFilterSubsteps))) return info_.last_predict = Status::kOutOfRange;
  const std::size_t nsub = nsub_real < S(1) ? 1u : static_cast<std::size_t>(nsub_real);
  const S h = dt_s / static_cast<S>(nsub);
  Vec6S x = x_;
  Mat6S P = P_;
  Vec3<S> rc = rc_, vc = vc_;
  const S j2 = cfg_.dynamics == RelativeDynamics::kTwoBodyJ2 ? cfg_.j2 : S(0);
  for (std::size_t i = 0; i < cap::kMaxFilterSubsteps; ++i) {
    if (i >= nsub) break;
    Mat6S Phi, Q;
    if (cfg_.dynamics == RelativeDynamics::kLinearEq4) {
      chief_rk4_step(rc, vc, cfg_.mu, h / S(2));
      discrete_model(rc, cfg_.mu, h, cfg_.accel_psd, Phi, Q);
      chief_rk4_step(rc, vc, cfg_.mu, h / S(2));
      x = Phi * x;
    } else {
      // EKF: the mean along the nonlinear relative motion, Phi and Q of eq 4 at the chief's midpoint.
      Vec3<S> rm = rc, vm = vc;
      chief_rk4_step_j2(rm, vm, cfg_.mu, j2, cfg_.r_earth_m, h / S(2));
      discrete_model(rm, cfg_.mu, h, cfg_.accel_psd, Phi, Q);
      Vec3<S> rho = x.template head<3>(), rhod = x.template tail<3>();
      relative_rk4_step(rc, vc, rho, rhod, cfg_.mu, j2, cfg_.r_earth_m, h);
      x.template head<3>() = rho;
      x.template tail<3>() = rhod;
    }
    const Mat6S Pn = Phi * P * Phi.transpose() + Q;
    P = (Pn + Pn.transpose()) * S(0.5);  // from a separate matrix: no aliasing with the transpose
  }
  if (!all_finite(x) || !all_finite(rc) || !all_finite(vc)) return info_.last_predict = Status::kNonFinite;
  if (!is_spd<S, 6>(P)) return info_.last_predict = Status::kNotPositiveDefinite;
  x_ = x;
  P_ = P;
  rc_ = rc;
  vc_ = vc;
  epoch_bearing_ = false;  // a new measurement epoch
  ++info_.steps;
  return info_.last_predict = Status::kOk;
}

template <typename S>
Vec3<S> RelativeNavFilter<S>::predicted_r_TC_C() const {
  // r_TC_C = A^T rho - X_i (paper 002 section 3.2, with A^T = dcm_CN and the camera offset X_i).
  return dcm_CN_ * x_.template head<3>() - cfg_.r_camera_C;
}

// The line-of-sight model (paper 002 section 3.2, Z_ang): the normalised image coordinates of
// r_TC_C, h = (y/x, z/x), and its Jacobian with respect to the state.
template <typename S>
bool RelativeNavFilter<S>::bearing_model(const Vec3<S>& r_C, Vec2<S>& h, Eigen::Matrix<S, 2, 6>& H) const {
  const S x = r_C(0);
  if (!(x > S(0)) || !is_finite(x)) return false;  // behind the camera: no line of sight
  h << r_C(1) / x, r_C(2) / x;
  Eigen::Matrix<S, 2, 3> dh;
  dh << -r_C(1) / (x * x), S(1) / x, S(0),
        -r_C(2) / (x * x), S(0), S(1) / x;
  H.setZero();
  H.template leftCols<3>() = dh * dcm_CN_;
  return true;
}

// One Kalman measurement update (paper 002 section 3.3, steps (3)/(4)): S = H P H^T + R, NIS gate,
// K = P H^T S^-1, Joseph-form covariance, symmetrised, Cholesky-checked. State kept on any failure.
template <typename S>
template <int M>
Status RelativeNavFilter<S>::kalman_update(const Eigen::Matrix<S, M, 1>& nu, const Eigen::Matrix<S, M, 6>& H,
                                           const Eigen::Matrix<S, M, M>& R, S gate, S& nis) {
  using MatM = Eigen::Matrix<S, M, M>;
  if (!all_finite(nu) || !all_finite(H) || !all_finite(R)) return Status::kNonFinite;
  const MatM S0 = H * P_ * H.transpose() + R;
  const MatM Sm = (S0 + S0.transpose()) * S(0.5);
  Eigen::LLT<MatM> llt(Sm);
  if (llt.info() != Eigen::Success) return Status::kNotPositiveDefinite;
  const Eigen::Matrix<S, M, 1> w = llt.solve(nu);
  nis = nu.dot(w);
  if (!is_finite(nis)) return Status::kNonFinite;
  if (nis > gate) return Status::kRejected;
  const Eigen::Matrix<S, M, 6> HP = H * P_;
  const Eigen::Matrix<S, M, 6> KT = llt.solve(HP);  // S^-1 H P = (P H^T S^-1)^T (S, P symmetric)
  const Eigen::Matrix<S, 6, M> K = KT.transpose();
  const Mat6S IKH = Mat6S::Identity() - K * H;
  const Mat6S Pj = IKH * P_ * IKH.transpose() + K * R * K.transpose();  // Joseph form
  const Mat6S P = (Pj + Pj.transpose()) * S(0.5);
  const Vec6S x = x_ + K * nu;
  if (!all_finite(x)) return Status::kNonFinite;
  if (!is_spd<S, 6>(P)) return Status::kNotPositiveDefinite;
  x_ = x;
  P_ = P;
  return Status::kOk;
}

// Step 1: line of sight (paper 002 section 3.3 (3)); R = (sigma_px / f)^2 I on (y/x, z/x). An
// iterated EKF: x_{i+1} = x^- + K_i (z - h(x_i) - H_i (x^- - x_i)), K_i and H_i at x_i, at most
// bearing_iterations times (1 = the paper's EKF step). The gate uses the NIS of the last
// linearisation, nu_i^T (H_i P^- H_i^T + R)^-1 nu_i (the prior's for one iteration): at the
// prior, a large prior error inflates the NIS by the model's curvature (docs/filter.md 2).
template <typename S>
Status RelativeNavFilter<S>::update_bearing(const Vec2<S>& uv_left_px) {
  if (!initialised_) return info_.last_bearing = Status::kNotInitialised;
  if (!all_finite(uv_left_px)) return info_.last_bearing = Status::kNonFinite;
  const StereoCamera<S>& c = cfg_.camera;
  const Vec2<S> z((uv_left_px(0) - c.cx_px) / c.focal_px, (uv_left_px(1) - c.cy_px) / c.focal_px);
  const S s = cfg_.pixel_sigma_px / c.focal_px;
  const Mat2R R = Mat2R::Identity() * (s * s);
  const S gate = gate_for(cfg_.gate_bearing_chi2, bearing_reject_run_);
  const Vec6S x_prior = x_;
  const Mat6S P_prior = P_;
  Vec6S xi = x_prior;
  Vec2<S> h;
  Eigen::Matrix<S, 2, 6> H;
  Status st = Status::kOk;
  std::uint8_t used = 0;
  S nis0 = S(0), nis = S(0);
  for (std::size_t i = 0; i < cap::kMaxFilterIterations; ++i) {
    if (i >= cfg_.bearing_iterations) break;
    x_ = xi;  // linearise at the iterate
    if (!bearing_model(predicted_r_TC_C(), h, H)) {
      st = Status::kOutOfRange;
      break;
    }
    x_ = x_prior;
    P_ = P_prior;
    // Innovation of the linearised model about xi, seen from the prior.
    const Vec2<S> nu = z - h - H * (x_prior - xi);
    st = kalman_update<2>(nu, H, R, std::numeric_limits<S>::max(), nis);
    if (i == 0) nis0 = nis;
    ++used;
    if (!ok(st)) break;
    const S step = (x_ - xi).template head<3>().norm();
    epoch_xlin_ = xi;
    epoch_h_ = h;
    epoch_H_ = H;
    xi = x_;
    if (step <= S(16) * std::numeric_limits<S>::epsilon() * (S(1) + xi.template head<3>().norm()))
      break;  // converged: the step is at the scalar's resolution
  }
  if (!ok(st) && used > 0 && nis0 > gate) st = Status::kRejected;  // an outlier at the prior that did not converge
  if (ok(st) && nis > gate) st = Status::kRejected;
  info_.nis_bearing = ok(st) || used == 0 ? nis : nis0;
  info_.bearing_iterations = used;
  if (ok(st)) {
    ++info_.bearing_accepted;
    epoch_bearing_ = true;
    epoch_uv_ = uv_left_px;
    epoch_z_ = z;
  } else {
    x_ = x_prior;  // the state is kept on any failure
    P_ = P_prior;
    if (st == Status::kRejected) ++info_.bearing_rejected;
  }
  if (ok(st) && released(bearing_reject_run_)) ++info_.gate_releases;
  count_gate(st, bearing_reject_run_);
  return info_.last_bearing = st;
}

// The gate of a step after `run` consecutive rejections: released (no gate) once the run reaches
// gate_release_after (0: never), so that a prediction in the gate's tail is not locked out.
template <typename S>
bool RelativeNavFilter<S>::released(std::uint32_t run) const {
  return cfg_.gate_release_after > 0 && run >= cfg_.gate_release_after;
}

template <typename S>
S RelativeNavFilter<S>::gate_for(S gate, std::uint32_t run) const {
  return released(run) ? std::numeric_limits<S>::max() : gate;
}

template <typename S>
void RelativeNavFilter<S>::count_gate(Status st, std::uint32_t& run) {
  if (ok(st)) {
    run = 0;
  } else if (st == Status::kRejected && run < std::numeric_limits<std::uint32_t>::max()) {
    ++run;
  }
}

// Step 2: stereo (paper 002 section 3.3 (4), at the state and covariance after step 1). The
// measurement noise comes from the estimated range: the first-order covariance of eq 1 at the
// pixels the estimate projects to (its depth variance is eq 3, (x^2 / (f B))^2 sigma_p^2).
template <typename S>
Status RelativeNavFilter<S>::update_stereo(const Vec2<S>& uv_left_px, const Vec2<S>& uv_right_px) {
  if (!initialised_) return info_.last_stereo = Status::kNotInitialised;
  if (!all_finite(uv_left_px) || !all_finite(uv_right_px)) return info_.last_stereo = Status::kNonFinite;
  if (cfg_.stereo_model == StereoModel::kDisparity) return info_.last_stereo = update_stereo_disparity(uv_left_px, uv_right_px);
  const StereoCamera<S>& c = cfg_.camera;
  Vec3<S> r_meas_C;
  const Status tri = triangulate_parallel(c, uv_left_px, uv_right_px, r_meas_C);  // paper 002 eq 1
  if (!ok(tri)) return info_.last_stereo = tri;
  const Vec3<S> r_C = predicted_r_TC_C();
  const S xh = r_C(0);
  if (!(xh > S(0))) return info_.last_stereo = Status::kOutOfRange;
  // Validity of the first-order stereo model (eq 3): one frame's relative depth sigma at the estimate.
  const S sd = std::sqrt(cfg_.pixel_sigma_px * cfg_.pixel_sigma_px + cfg_.match_sigma_px * cfg_.match_sigma_px);
  if (xh * sd / (c.focal_px * c.baseline_m) > cfg_.max_depth_rel_sigma) return info_.last_stereo = Status::kOutOfRange;
  // Pixels of the estimate and the Jacobian of eq 1 there; pixel covariance diag(sp^2, sp^2, sm^2).
  const Vec2<S> uv_hat(c.cx_px + c.focal_px * r_C(1) / xh, c.cy_px + c.focal_px * r_C(2) / xh);
  const S p_hat = c.focal_px * c.baseline_m / xh;
  const Mat3<S> J = triangulation_jacobian(c, uv_hat, uv_hat(0) - p_hat);
  const S sp2 = cfg_.pixel_sigma_px * cfg_.pixel_sigma_px, sm2 = cfg_.match_sigma_px * cfg_.match_sigma_px;
  const Vec3<S> sig(sp2, sp2, sm2);
  Eigen::Matrix<S, 3, 6> Hs = Eigen::Matrix<S, 3, 6>::Zero();
  Hs.template leftCols<3>() = dcm_CN_;
  Status st;
  const bool same_pixels = epoch_bearing_ && uv_left_px == epoch_uv_;
  if (cfg_.stereo_model == StereoModel::kDecorrelated && same_pixels) {
    // Decorrelation (docs/filter.md): z2 = depth x = f B / p, z1 = bearing; C21 = Jx Sig Jb^T,
    // W = C21 R1^-1, z2' = z2 - W z1, h2' = h2 - W h1, R2' = var(x) - W C12.
    Eigen::Matrix<S, 1, 3> Jx = J.row(0);
    Eigen::Matrix<S, 2, 3> Jb = Eigen::Matrix<S, 2, 3>::Zero();
    Jb(0, 0) = S(1) / c.focal_px;
    Jb(1, 1) = S(1) / c.focal_px;
    const Eigen::Matrix<S, 1, 2> C21 = Jx * sig.asDiagonal() * Jb.transpose();
    const Mat2R R1 = Jb * sig.asDiagonal() * Jb.transpose();
    const Eigen::Matrix<S, 1, 1> var_x = Jx * sig.asDiagonal() * Jx.transpose();
    const Mat2R R1i = R1.inverse();  // R1 diagonal, positive (validated sigmas)
    const Eigen::Matrix<S, 1, 2> W = C21 * R1i;
    const Eigen::Matrix<S, 1, 1> WC = W * C21.transpose();
    const S R2p = var_x(0, 0) - WC(0, 0);
    // The bearing part at step 1's own linearisation (point x_lin, h1 and H1 there), so that the
    // two steps are one joint update of the linearised model: z1 - h1 - H1 (x - x_lin).
    const Vec2<S> nu1 = epoch_z_ - epoch_h_ - epoch_H_ * (x_ - epoch_xlin_);
    Eigen::Matrix<S, 1, 1> nu, R;
    const Eigen::Matrix<S, 1, 1> Wnu = W * nu1;
    nu(0) = (r_meas_C(0) - xh) - Wnu(0, 0);
    R(0, 0) = R2p;
    const Eigen::Matrix<S, 1, 6> H = Hs.row(0) - W * epoch_H_;
    info_.stereo_dof = 1;
    st = kalman_update<1>(nu, H, R, gate_for(cfg_.gate_depth_chi2, stereo_reject_run_), info_.nis_stereo);
  } else {
    // The stereo position with its own covariance, independent of any bearing (the paper's model).
    const Mat3<S> R = J * sig.asDiagonal() * J.transpose();
    info_.stereo_dof = 3;
    st = kalman_update<3>(r_meas_C - r_C, Hs, R, gate_for(cfg_.gate_stereo_chi2, stereo_reject_run_), info_.nis_stereo);
  }
  if (ok(st)) {
    ++info_.stereo_accepted;
    if (released(stereo_reject_run_)) ++info_.gate_releases;
  } else if (st == Status::kRejected) {
    ++info_.stereo_rejected;
  }
  count_gate(st, stereo_reject_run_);
  return info_.last_stereo = st;
}

// The iterated EKF of a pixel measurement (Gauss-Newton; Bell & Cathey 1993): x_{i+1} = x^- +
// K_i (z - h(x_i) - H_i (x^- - x_i)), K_i and H_i at x_i, at most bearing_iterations times; the gate
// uses the NIS of the last linearisation (as update_bearing). The state and covariance are kept on
// any failure.
template <typename S>
template <int M, typename Model>
Status RelativeNavFilter<S>::iterated_update(const Eigen::Matrix<S, M, 1>& z, const Eigen::Matrix<S, M, M>& R,
                                             S gate, const Model& model, S& nis) {
  const Vec6S x_prior = x_;
  const Mat6S P_prior = P_;
  Vec6S xi = x_prior;
  Eigen::Matrix<S, M, 1> h = Eigen::Matrix<S, M, 1>::Zero();
  Eigen::Matrix<S, M, 6> H = Eigen::Matrix<S, M, 6>::Zero();
  Status st = Status::kOk;
  S nis0 = S(0), nis_i = S(0);
  std::size_t used = 0;
  for (std::size_t i = 0; i < cap::kMaxFilterIterations; ++i) {
    if (i >= cfg_.bearing_iterations) break;
    x_ = xi;
    const bool projects = model(predicted_r_TC_C(), h, H);
    x_ = x_prior;
    P_ = P_prior;
    if (!projects) {
      st = Status::kOutOfRange;
      break;
    }
    const Eigen::Matrix<S, M, 1> nu = z - h - H * (x_prior - xi);
    st = kalman_update<M>(nu, H, R, std::numeric_limits<S>::max(), nis_i);
    if (i == 0) nis0 = nis_i;
    ++used;
    if (!ok(st)) break;
    const S step = (x_ - xi).template head<3>().norm();
    xi = x_;
    if (step <= S(16) * std::numeric_limits<S>::epsilon() * (S(1) + xi.template head<3>().norm())) break;
  }
  if (!ok(st) && used > 0 && nis0 > gate) st = Status::kRejected;  // an outlier at the prior that did not converge
  if (ok(st) && nis_i > gate) st = Status::kRejected;
  nis = ok(st) || used == 0 ? nis_i : nis0;
  if (!ok(st)) {
    x_ = x_prior;
    P_ = P_prior;
  }
  return st;
}

// Step 2 in disparity space (StereoModel::kDisparity; paper 002 section 3.3 (4) with eq 1's pixels
// as the measurement). Pixels m = (u_L, v_L, u_R), independent, Gaussian, Sigma = diag(sp^2, sp^2,
// sm^2). The disparity p = u_L - u_R, decorrelated from the bearing b_u = (u_L - c_x)/f as in
// docs/filter.md 3 (W = f): p - f b_u = c_x - u_R, whose noise is u_R's alone and independent of
// (u_L, v_L) exactly. So after the same epoch's bearing, step 2 is the right camera's normalised
// column (u_R - c_x)/f = (y - B)/x (1 dof); without it, all three normalised pixels (3 dof). Eq 3 is
// this measurement's depth variance to first order; unlike the depth f B / p, the pixels stay
// Gaussian when the disparity is comparable to its noise (at 36.7 km), and p <= 0 is kept.
template <typename S>
Status RelativeNavFilter<S>::update_stereo_disparity(const Vec2<S>& uv_left_px, const Vec2<S>& uv_right_px) {
  const StereoCamera<S>& c = cfg_.camera;
  const S f = c.focal_px, B = c.baseline_m;
  const bool same_pixels = epoch_bearing_ && uv_left_px == epoch_uv_;
  const Mat3<S>& A = dcm_CN_;
  Status st;
  if (same_pixels) {
    const Eigen::Matrix<S, 1, 1> z((uv_right_px(0) - c.cx_px) / f);
    const S s = cfg_.match_sigma_px / f;
    const Eigen::Matrix<S, 1, 1> R(s * s);
    // h = (y - B)/x, the right camera's normalised column.
    auto model = [&A, B](const Vec3<S>& r, Eigen::Matrix<S, 1, 1>& h, Eigen::Matrix<S, 1, 6>& H) {
      const S x = r(0);
      if (!(x > S(0)) || !is_finite(x)) return false;
      h(0) = (r(1) - B) / x;
      const Eigen::Matrix<S, 1, 3> dh(-(r(1) - B) / (x * x), S(1) / x, S(0));
      H.setZero();
      H.template leftCols<3>() = dh * A;
      return true;
    };
    info_.stereo_dof = 1;
    st = iterated_update<1>(z, R, gate_for(cfg_.gate_depth_chi2, stereo_reject_run_), model, info_.nis_stereo);
  } else {
    const Vec3<S> z((uv_left_px(0) - c.cx_px) / f, (uv_left_px(1) - c.cy_px) / f, (uv_right_px(0) - c.cx_px) / f);
    const S sp = cfg_.pixel_sigma_px / f, sm = cfg_.match_sigma_px / f;
    const Mat3<S> R = Vec3<S>(sp * sp, sp * sp, sm * sm).asDiagonal();
    // h = (y/x, z/x, (y - B)/x): both cameras' normalised pixels.
    auto model = [&A, B](const Vec3<S>& r, Vec3<S>& h, Eigen::Matrix<S, 3, 6>& H) {
      const S x = r(0);
      if (!(x > S(0)) || !is_finite(x)) return false;
      h << r(1) / x, r(2) / x, (r(1) - B) / x;
      Mat3<S> dh;
      dh << -r(1) / (x * x), S(1) / x, S(0),
            -r(2) / (x * x), S(0), S(1) / x,
            -(r(1) - B) / (x * x), S(1) / x, S(0);
      H.setZero();
      H.template leftCols<3>() = dh * A;
      return true;
    };
    info_.stereo_dof = 3;
    st = iterated_update<3>(z, R, gate_for(cfg_.gate_stereo_chi2, stereo_reject_run_), model, info_.nis_stereo);
  }
  if (ok(st)) {
    ++info_.stereo_accepted;
    if (released(stereo_reject_run_)) ++info_.gate_releases;
  } else if (st == Status::kRejected) {
    ++info_.stereo_rejected;
  }
  count_gate(st, stereo_reject_run_);
  return st;
}

template class RelativeNavFilter<float>;
template class RelativeNavFilter<double>;
template struct RelativeNavConfig<float>;
template struct RelativeNavConfig<double>;

}  // namespace stereonav
