// Dense RGB-D alignment (tracking by Gauss-Newton): the residuals, their Jacobians and one
// pixel's contribution to the 6x6 normal equations, written once for the CPU reference and
// the CUDA kernels.
//
// Unknown: the live camera's pose X = cam_from_world (4x4). A step is a twist
// delta = (v, w) (translation first, metres; rotation, radians) applied on the left,
//
//   X <- exp(delta^) X,
//
// as everywhere in glc_slam (ARCHITECTURE.md, conventions), so that the Gauss-Newton Hessian
// below is the information of the pose in exactly the coordinates the pose graph uses.
//
// Reference views r (the map rendered at the predicted pose; optionally the previous frame)
// come with their own cam_from_world C_r. A live pixel u with depth z back-projects to
// p = z K^-1 (u, v, 1)^T in the live camera, and lands in the reference camera at
//
//   q(delta) = C_r X^-1 exp(-delta^) p = R p' + t,   (R, t) = ref_from_live = C_r X^-1,
//
// with p' = exp(-delta^) p = p - v - w x p + O(|delta|^2). Hence, at delta = 0,
//
//   dq/dv = -R,   dq/dw = R [p]x          (3x6: J_q = [-R | R [p]x]).
//
// Every residual below is r = a^T q + (terms constant in delta) for some 3-vector a (to first
// order), so its Jacobian is a^T J_q. With m = R^T a (the same vector in the live camera),
//
//   a^T J_q = [ -m^T | m^T [p]x ] = [ -m^T | (m x p)^T ]            (*)
//
// because m^T [p]x x = m . (p x x) = x . (m x p).
//
// 1. Point-to-plane ICP on depth (KinectFusion's projective association). q projects to the
//    reference pixel u' = round(pi(K q)); s = D_r(u') K^-1 (u', 1) is the reference point
//    there and n its normal (from central differences of the back-projected reference depth,
//    turned towards the camera). With the association held fixed over one step,
//
//      r_g = n . (q - s),    a = n.
//
//    It is divided by the depth noise sigma(z) = sigma_0 + sigma_2 (z - 0.4)^2 (Nguyen et
//    al. 2012, the Kinect's axial model; z = q_z, treated as a constant in the step, as IRLS
//    does with its weights): e_g = r_g / sigma(q_z).
//
// 2. Photometric term on intensity. With I_r sampled bilinearly at the continuous projection
//    (x', y') = pi(K q) = (f_x q_x / q_z + c_x, f_y q_y / q_z + c_y) and I_l the live intensity,
//
//      r_p = I_r(x', y') - I_l(u),    e_p = r_p / sigma_I,
//
//    and by the chain rule through the image gradient g_I = (dI_r/dx, dI_r/dy) (precomputed
//    per level, sampled bilinearly like I_r):
//
//      a = [ g_x f_x / q_z,   g_y f_y / q_z,   -(g_x f_x q_x + g_y f_y q_y) / q_z^2 ].
//
//    The pixel is used only where the reference is not occluded there:
//    |D_r(u') - q_z| < max_distance.
//
// 3. Robust weights (IRLS): Huber on the normalised residual e with threshold k,
//
//      rho(e) = e^2 / 2 (|e| <= k),  k (|e| - k/2) (else);   w(e) = rho'(e) / e = min(1, k/|e|),
//
//    and the pixel adds to the normal equations of sum_terms lambda rho(e):
//
//      H += lambda w J^T J / sigma^2,    g += lambda w J^T r / sigma^2,    cost += lambda rho(e)
//
//    (lambda = 1 for ICP, photometric_weight for the intensity term). The step solves
//    (H + mu diag(H)) delta = -g.
//
// Reference pixels with rendered alpha below min_alpha are "not covered" (the map has nothing
// there yet): such a live pixel is tried against the next reference instead (the previous
// frame, when one is given), so that surfaces entering at the image border still constrain
// the pose. A reference without alpha covers every pixel with depth.
#pragma once

#include <cmath>
#include <cstdint>

#include "common/host_device.h"

namespace glc::align {

// One pyramid level of one image, row-major (H, W) float32 planes on the backend's device.
struct AlignImage {
  const float* intensity = nullptr;  // (H, W) in [0, 1]
  const float* depth = nullptr;      // (H, W) metres, 0 = no measurement
  const float* alpha = nullptr;      // (H, W) or null (= fully covered)
  const float* grad_x = nullptr;     // (H, W) dI/dx per pixel; references only
  const float* grad_y = nullptr;     // (H, W) dI/dy per pixel; references only
};

// Intrinsics of one level (shared by the live frame and its references).
struct LevelCamera {
  int width = 0;
  int height = 0;
  float fx = 0.0f, fy = 0.0f, cx = 0.0f, cy = 0.0f;
};

// Set from glc_slam's TrackingConfig (no defaults that matter here, so there is one source).
struct AlignParams {
  float photometric_weight = 1.0f;        // lambda of the intensity term
  float intensity_sigma = 0.02f;          // sigma_I, intensity units
  float depth_sigma_base = 0.0012f;       // sigma_0, metres
  float depth_sigma_quadratic = 0.0019f;  // sigma_2, metres per m^2
  float huber_geometric = 3.0f;           // k on e_g
  float huber_photometric = 3.0f;         // k on e_p
  float max_distance = 0.1f;              // |q - s| above: not the same surface (metres)
  float min_alpha = 0.9f;                 // rendered alpha below: not covered by the map
  float max_depth = 10.0f;                // live depth above: ignored (metres)
  float depth_jump = 0.1f;                // neighbours further apart (metres): no normal
};

// The per-pixel sums of one evaluation, summed over pixels.
inline constexpr int kHessianEntries = 21;  // upper triangle of the 6x6, row by row
enum SumIndex : int {
  kGradient = kHessianEntries,  // 6 entries of g
  kCost = kGradient + 6,        // sum lambda rho(e)
  kGeometricCount,              // ICP residuals used
  kPhotometricCount,            // intensity residuals used
  kLivePixels,                  // live pixels with a usable depth
  kSecondaryPixels,             // live pixels matched against the second reference
  kGeometricInliers,            // ICP residuals within the Huber threshold (|e_g| <= k)
  kSumCount,
};

// ref_from_live (R row-major, t) as float numbers: what a kernel receives per reference.
template <typename T>
struct RigidTransform {
  T r[9];
  T t[3];
};

template <typename T>
GLC_HOST_DEVICE T Max(T a, T b) {
  return a > b ? a : b;
}
template <typename T>
GLC_HOST_DEVICE T AbsValue(T a) {
  return a < T(0) ? -a : a;
}

template <typename T>
GLC_HOST_DEVICE void Transform(const RigidTransform<T>& x, const T p[3], T out[3]) {
  for (int i = 0; i < 3; ++i)
    out[i] = x.r[3 * i] * p[0] + x.r[3 * i + 1] * p[1] + x.r[3 * i + 2] * p[2] + x.t[i];
}

// R^T a (a reference-frame vector expressed in the live camera).
template <typename T>
GLC_HOST_DEVICE void RotateBack(const RigidTransform<T>& x, const T a[3], T out[3]) {
  for (int i = 0; i < 3; ++i) out[i] = x.r[i] * a[0] + x.r[3 + i] * a[1] + x.r[6 + i] * a[2];
}

template <typename T>
GLC_HOST_DEVICE void Cross(const T a[3], const T b[3], T out[3]) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

template <typename T>
GLC_HOST_DEVICE T Dot(const T a[3], const T b[3]) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

template <typename T>
GLC_HOST_DEVICE void BackProject(const LevelCamera& cam, T x, T y, T z, T out[3]) {
  out[0] = (x - T(cam.cx)) / T(cam.fx) * z;
  out[1] = (y - T(cam.cy)) / T(cam.fy) * z;
  out[2] = z;
}

// Equation (*): the 6-vector Jacobian of a residual whose first-order part is a^T q.
template <typename T>
GLC_HOST_DEVICE void TwistJacobian(const RigidTransform<T>& ref_from_live, const T a[3],
                                   const T p[3], T jacobian[6]) {
  T m[3], mxp[3];
  RotateBack(ref_from_live, a, m);
  Cross(m, p, mxp);
  for (int i = 0; i < 3; ++i) {
    jacobian[i] = -m[i];
    jacobian[3 + i] = mxp[i];
  }
}

template <typename T>
GLC_HOST_DEVICE T DepthSigma(const AlignParams& params, T z) {
  const T d = z - T(0.4);
  return T(params.depth_sigma_base) + T(params.depth_sigma_quadratic) * d * d;
}

// Huber: returns rho(e) and sets the IRLS weight w = min(1, k / |e|).
template <typename T>
GLC_HOST_DEVICE T Huber(T e, T k, T* weight) {
  const T a = AbsValue(e);
  if (a <= k) {
    *weight = T(1);
    return T(0.5) * e * e;
  }
  *weight = k / a;
  return k * (a - T(0.5) * k);
}

// The reference point s and its camera-facing unit normal n at the integer pixel (x, y).
// False where the depth or a neighbour is missing, or neighbours jump by more than depth_jump.
template <typename T>
GLC_HOST_DEVICE bool ReferencePointNormal(const LevelCamera& cam, const float* depth, int x, int y,
                                          const AlignParams& params, T s[3], T n[3]) {
  if (x < 1 || y < 1 || x >= cam.width - 1 || y >= cam.height - 1) return false;
  const int64_t row = static_cast<int64_t>(y) * cam.width;
  const T d = depth[row + x];
  const T left = depth[row + x - 1], right = depth[row + x + 1];
  const T up = depth[row - cam.width + x], down = depth[row + cam.width + x];
  if (!(d > T(0)) || !(left > T(0)) || !(right > T(0)) || !(up > T(0)) || !(down > T(0)))
    return false;
  const T jump = T(params.depth_jump);
  if (AbsValue(left - d) > jump || AbsValue(right - d) > jump || AbsValue(up - d) > jump ||
      AbsValue(down - d) > jump)
    return false;
  T pl[3], pr[3], pu[3], pd[3];
  BackProject(cam, T(x - 1), T(y), left, pl);
  BackProject(cam, T(x + 1), T(y), right, pr);
  BackProject(cam, T(x), T(y - 1), up, pu);
  BackProject(cam, T(x), T(y + 1), down, pd);
  BackProject(cam, T(x), T(y), d, s);
  const T dx[3] = {pr[0] - pl[0], pr[1] - pl[1], pr[2] - pl[2]};
  const T dy[3] = {pd[0] - pu[0], pd[1] - pu[1], pd[2] - pu[2]};
  Cross(dx, dy, n);
  const T norm2 = Dot(n, n);
  if (!(norm2 > T(0))) return false;
  T inv = T(1) / sqrt(norm2);
  if (Dot(n, s) > T(0)) inv = -inv;  // towards the camera
  for (int i = 0; i < 3; ++i) n[i] *= inv;
  return true;
}

// Bilinear sample of plane at the continuous pixel (x, y) (pixel centres at integers).
// False when the 2x2 footprint leaves the image.
template <typename T>
GLC_HOST_DEVICE bool Bilinear(const float* plane, int width, int height, T x, T y, T* value) {
  const int x0 = static_cast<int>(floor(x)), y0 = static_cast<int>(floor(y));
  if (x0 < 0 || y0 < 0 || x0 >= width - 1 || y0 >= height - 1) return false;
  const T fx = x - T(x0), fy = y - T(y0);
  const int64_t i = static_cast<int64_t>(y0) * width + x0;
  const T top = T(plane[i]) * (T(1) - fx) + T(plane[i + 1]) * fx;
  const T bottom = T(plane[i + width]) * (T(1) - fx) + T(plane[i + width + 1]) * fx;
  *value = top * (T(1) - fy) + bottom * fy;
  return true;
}

// One residual of one pixel: value r, Jacobian J (1x6), noise sigma, Huber threshold k and
// the term's weight lambda. valid = false: the residual is not used.
template <typename T>
struct Residual {
  bool valid = false;
  T r = T(0);
  T jacobian[6] = {T(0), T(0), T(0), T(0), T(0), T(0)};
  T sigma = T(1);
  T huber = T(1);
  T lambda = T(1);
};

// What a live pixel gives against one reference.
template <typename T>
struct PixelResiduals {
  bool covered = false;  // the reference has data (alpha >= min_alpha) where q lands
  Residual<T> geometric;
  Residual<T> photometric;
};

// The residuals of live point p (live camera, its live intensity i_live) against reference
// `ref` whose pose relative to the live camera is ref_from_live.
template <typename T>
GLC_HOST_DEVICE PixelResiduals<T> PixelAgainstReference(const LevelCamera& cam,
                                                        const AlignImage& ref,
                                                        const RigidTransform<T>& ref_from_live,
                                                        const T p[3], T i_live,
                                                        const AlignParams& params) {
  PixelResiduals<T> out;
  T q[3];
  Transform(ref_from_live, p, q);
  if (!(q[2] > T(1e-3))) return out;
  const T x = T(cam.fx) * q[0] / q[2] + T(cam.cx);
  const T y = T(cam.fy) * q[1] / q[2] + T(cam.cy);
  if (!(x >= T(0) && y >= T(0) && x <= T(cam.width - 1) && y <= T(cam.height - 1))) return out;
  const int xi = static_cast<int>(floor(x + T(0.5))), yi = static_cast<int>(floor(y + T(0.5)));
  const int64_t nearest = static_cast<int64_t>(yi) * cam.width + xi;
  if (ref.alpha != nullptr && !(ref.alpha[nearest] >= params.min_alpha)) return out;
  const T d_ref = ref.depth[nearest];
  if (!(d_ref > T(0))) return out;  // a hole in the reference: no data, not covered
  out.covered = true;
  const T max_distance = T(params.max_distance);
  T s[3], n[3];
  if (ReferencePointNormal(cam, ref.depth, xi, yi, params, s, n)) {
    const T diff[3] = {q[0] - s[0], q[1] - s[1], q[2] - s[2]};
    if (Dot(diff, diff) < max_distance * max_distance) {
      Residual<T>& g = out.geometric;
      g.valid = true;
      g.r = Dot(n, diff);
      TwistJacobian(ref_from_live, n, p, g.jacobian);
      g.sigma = DepthSigma(params, q[2]);
      g.huber = T(params.huber_geometric);
      g.lambda = T(1);
    }
  }
  if (params.photometric_weight > 0.0f && AbsValue(d_ref - q[2]) < max_distance) {
    T i_ref, gx, gy;
    if (Bilinear(ref.intensity, cam.width, cam.height, x, y, &i_ref) &&
        Bilinear(ref.grad_x, cam.width, cam.height, x, y, &gx) &&
        Bilinear(ref.grad_y, cam.width, cam.height, x, y, &gy)) {
      Residual<T>& ph = out.photometric;
      const T inv_z = T(1) / q[2];
      const T a[3] = {gx * T(cam.fx) * inv_z, gy * T(cam.fy) * inv_z,
                      -(gx * T(cam.fx) * q[0] + gy * T(cam.fy) * q[1]) * inv_z * inv_z};
      ph.valid = true;
      ph.r = i_ref - i_live;
      TwistJacobian(ref_from_live, a, p, ph.jacobian);
      ph.sigma = T(params.intensity_sigma);
      ph.huber = T(params.huber_photometric);
      ph.lambda = T(params.photometric_weight);
    }
  }
  return out;
}

// The live point of pixel (x, y) of the level; false without a usable depth.
template <typename T>
GLC_HOST_DEVICE bool LivePoint(const LevelCamera& cam, const AlignImage& live, int64_t pixel,
                               const AlignParams& params, T p[3], T* intensity) {
  const float z = live.depth[pixel];
  if (!(z > 0.0f) || !(z <= params.max_depth)) return false;
  const int x = static_cast<int>(pixel % cam.width), y = static_cast<int>(pixel / cam.width);
  BackProject(cam, T(x), T(y), T(z), p);
  *intensity = live.intensity[pixel];
  return true;
}

// Adds one residual's share to the sums (layout: SumIndex).
template <typename T, typename Acc>
GLC_HOST_DEVICE void AddResidual(const Residual<T>& res, Acc* sums) {
  if (!res.valid) return;
  const T e = res.r / res.sigma;
  T w;
  const T rho = Huber(e, res.huber, &w);
  const T scale = res.lambda * w / (res.sigma * res.sigma);
  int k = 0;
  for (int i = 0; i < 6; ++i) {
    const T ji = scale * res.jacobian[i];
    for (int j = i; j < 6; ++j) sums[k++] += Acc(ji * res.jacobian[j]);
    sums[kGradient + i] += Acc(ji * res.r);
  }
  sums[kCost] += Acc(res.lambda * rho);
}

// The whole contribution of live pixel `pixel`: against the first reference that covers it.
template <typename T, typename Acc>
GLC_HOST_DEVICE void AccumulatePixel(const LevelCamera& cam, const AlignImage& live,
                                     const AlignImage* refs, const RigidTransform<T>* ref_from_live,
                                     int num_refs, int64_t pixel, const AlignParams& params,
                                     Acc* sums) {
  T p[3], i_live;
  if (!LivePoint(cam, live, pixel, params, p, &i_live)) return;
  sums[kLivePixels] += Acc(1);
  for (int r = 0; r < num_refs; ++r) {
    const PixelResiduals<T> res =
        PixelAgainstReference(cam, refs[r], ref_from_live[r], p, i_live, params);
    if (!res.covered) continue;
    AddResidual(res.geometric, sums);
    AddResidual(res.photometric, sums);
    if (res.geometric.valid) {
      sums[kGeometricCount] += Acc(1);
      const T e = res.geometric.r / res.geometric.sigma;
      if (AbsValue(e) <= res.geometric.huber) sums[kGeometricInliers] += Acc(1);
    }
    if (res.photometric.valid) sums[kPhotometricCount] += Acc(1);
    if (r > 0) sums[kSecondaryPixels] += Acc(1);
    return;
  }
}

}  // namespace glc::align
