#include "mesh/mesh_depth.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "common/check.h"

namespace glc::mesh {
namespace {

struct CameraPoint {
  double x, y, z;
};

// The part of triangle (a, b, c) with z >= near: 0, 3 or 4 vertices (Sutherland-Hodgman
// against one plane). Returns the vertex count.
int ClipToNear(const std::array<CameraPoint, 3>& triangle, double near,
               std::array<CameraPoint, 4>& polygon) {
  int count = 0;
  for (int k = 0; k < 3; ++k) {
    const CameraPoint& p = triangle[k];
    const CameraPoint& q = triangle[(k + 1) % 3];
    const bool p_in = p.z >= near, q_in = q.z >= near;
    if (p_in) polygon[count++] = p;
    if (p_in != q_in) {  // the edge crosses the plane: add the crossing point
      const double t = (near - p.z) / (q.z - p.z);
      polygon[count++] = {p.x + t * (q.x - p.x), p.y + t * (q.y - p.y), near};
    }
  }
  return count;
}

// Draws one triangle given in camera coordinates (all z >= near > 0) into the z-buffer.
void DrawTriangle(const CameraPoint& a, const CameraPoint& b, const CameraPoint& c,
                  const PinholeView& view, int32_t face, float* depth, int32_t* face_ids) {
  const double u0 = view.fx * a.x / a.z + view.cx, v0 = view.fy * a.y / a.z + view.cy;
  const double u1 = view.fx * b.x / b.z + view.cx, v1 = view.fy * b.y / b.z + view.cy;
  const double u2 = view.fx * c.x / c.z + view.cx, v2 = view.fy * c.y / c.z + view.cy;
  const double area = (u1 - u0) * (v2 - v0) - (u2 - u0) * (v1 - v0);
  if (!(std::abs(area) > 1e-12)) return;  // degenerate (or NaN) on screen: covers no centre
  const double i_min = std::max(0.0, std::ceil(std::min({u0, u1, u2})));
  const double i_max = std::min(view.width - 1.0, std::floor(std::max({u0, u1, u2})));
  const double j_min = std::max(0.0, std::ceil(std::min({v0, v1, v2})));
  const double j_max = std::min(view.height - 1.0, std::floor(std::max({v0, v1, v2})));
  if (i_min > i_max || j_min > j_max) return;
  const double inv_area = 1.0 / area;
  const double w0 = 1.0 / a.z, w1 = 1.0 / b.z, w2 = 1.0 / c.z;
  for (int j = static_cast<int>(j_min); j <= static_cast<int>(j_max); ++j) {
    for (int i = static_cast<int>(i_min); i <= static_cast<int>(i_max); ++i) {
      // Barycentrics from signed areas; dividing by the triangle's signed area makes them
      // non-negative inside for either winding.
      const double b0 = ((u1 - i) * (v2 - j) - (u2 - i) * (v1 - j)) * inv_area;
      const double b1 = ((u2 - i) * (v0 - j) - (u0 - i) * (v2 - j)) * inv_area;
      const double b2 = 1.0 - b0 - b1;
      if (b0 < 0 || b1 < 0 || b2 < 0) continue;
      const float z = static_cast<float>(1.0 / (b0 * w0 + b1 * w1 + b2 * w2));
      const int64_t at = static_cast<int64_t>(j) * view.width + i;
      if (depth[at] == 0.0f || z < depth[at]) {
        depth[at] = z;
        if (face_ids != nullptr) face_ids[at] = face;
      }
    }
  }
}

}  // namespace

void ValidateMeshDepthArgs(int64_t vertex_count, const int32_t* faces, int64_t face_count,
                           const PinholeView& view, double near) {
  GLC_CHECK_ARG(view.width > 0 && view.height > 0, "mesh depth: width and height must be > 0, got ",
                view.width, "x", view.height);
  GLC_CHECK_ARG(std::isfinite(view.fx) && std::isfinite(view.fy) && view.fx > 0 && view.fy > 0,
                "mesh depth: focal lengths must be finite and > 0, got fx=", view.fx,
                " fy=", view.fy);
  GLC_CHECK_ARG(std::isfinite(view.cx) && std::isfinite(view.cy),
                "mesh depth: the principal point must be finite");
  GLC_CHECK_ARG(std::isfinite(near) && near > 0, "mesh depth: near must be finite and > 0, got ",
                near);
  GLC_CHECK_ARG(vertex_count >= 0 && face_count >= 0, "mesh depth: negative sizes");
  GLC_CHECK_ARG(face_count <= std::numeric_limits<int32_t>::max(), "mesh depth: ", face_count,
                " faces are more than int32 face ids reach");
  for (int64_t f = 0; f < 3 * face_count; ++f)
    GLC_CHECK_ARG(faces[f] >= 0 && faces[f] < vertex_count, "mesh depth: face ", f / 3,
                  " names vertex ", faces[f], " of ", vertex_count);
}

void RenderMeshDepth(const double* vertices, int64_t vertex_count, const int32_t* faces,
                     int64_t face_count, const double* cam_from_world, const PinholeView& view,
                     double near, float* depth, int32_t* face_ids) {
  ValidateMeshDepthArgs(vertex_count, faces, face_count, view, near);
  const int64_t pixels = static_cast<int64_t>(view.width) * view.height;
  std::fill(depth, depth + pixels, 0.0f);
  if (face_ids != nullptr) std::fill(face_ids, face_ids + pixels, -1);
  const double* T = cam_from_world;
  std::vector<CameraPoint> camera(static_cast<size_t>(vertex_count));
  for (int64_t v = 0; v < vertex_count; ++v) {
    const double x = vertices[3 * v], y = vertices[3 * v + 1], z = vertices[3 * v + 2];
    camera[v] = {T[0] * x + T[1] * y + T[2] * z + T[3], T[4] * x + T[5] * y + T[6] * z + T[7],
                 T[8] * x + T[9] * y + T[10] * z + T[11]};
  }
  std::array<CameraPoint, 4> polygon;
  for (int64_t f = 0; f < face_count; ++f) {
    const std::array<CameraPoint, 3> triangle = {camera[faces[3 * f]], camera[faces[3 * f + 1]],
                                                 camera[faces[3 * f + 2]]};
    if (!(triangle[0].z >= near || triangle[1].z >= near || triangle[2].z >= near)) continue;
    const int count = ClipToNear(triangle, near, polygon);
    for (int k = 1; k + 1 < count; ++k)
      DrawTriangle(polygon[0], polygon[k], polygon[k + 1], view, static_cast<int32_t>(f), depth,
                   face_ids);
  }
}

}  // namespace glc::mesh
