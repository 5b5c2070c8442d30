// Krylov angles (pitch theta, yaw psi, roll phi) of paper 001 and their transition matrix.
#pragma once

#include "stereonav/core/types.hpp"

namespace stereonav {

/// Transition matrix A from body frame 1 to body frame 2 parameterised by Krylov angles,
/// paper 001 (the matrix a_ij printed after Fig. 1): theta = pitch, psi = yaw, phi = roll [rad].
/// It equals the 3-2-1 sequence R1(phi) R2(theta) R3(psi) (yaw psi about z, pitch theta about y,
/// roll phi about x), a passive DCM.
template <typename S>
inline Mat3<S> dcm_from_krylov(S theta, S psi, S phi) {
  const S ct = std::cos(theta), st = std::sin(theta);
  const S cp = std::cos(psi), sp = std::sin(psi);
  const S cf = std::cos(phi), sf = std::sin(phi);
  Mat3<S> a;
  a << ct * cp, ct * sp, -st,
       -cf * sp + sf * st * cp, cf * cp + sp * st * sf, sf * ct,
       sf * sp + cf * st * cp, -sf * cp + cf * st * sp, ct * cf;
  return a;
}

/// Krylov angles (theta, psi, phi) [rad] of a DCM built by dcm_from_krylov; theta in [-pi/2, pi/2].
/// At |theta| = pi/2 (gimbal lock) psi is set to 0 and the remaining angle goes to phi.
template <typename S>
inline Vec3<S> krylov_from_dcm(const Mat3<S>& a) {
  S s = -a(0, 2);
  s = s > S(1) ? S(1) : (s < S(-1) ? S(-1) : s);
  const S theta = std::asin(s);
  if (std::abs(s) > S(1) - S(1e-7)) {
    const S phi = std::atan2(-a(2, 1), a(1, 1));
    return Vec3<S>(theta, S(0), phi);
  }
  return Vec3<S>(theta, std::atan2(a(0, 1), a(0, 0)), std::atan2(a(1, 2), a(2, 2)));
}

}  // namespace stereonav
