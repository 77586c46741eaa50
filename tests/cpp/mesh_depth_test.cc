// The mesh depth z-buffer of mesh_depth.h: a fronto-parallel and a tilted plane against the
// ray-plane intersection (perspective-correct depth), occlusion in either face order, a floor
// that reaches behind the camera (near-plane clipping), empty views, and argument errors.
#include "mesh/mesh_depth.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace glc::mesh {
namespace {

constexpr std::array<double, 16> kIdentity = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};

PinholeView View() {
  PinholeView view;
  view.fx = 40;
  view.fy = 40;
  view.cx = 31.5;
  view.cy = 23.5;
  view.width = 64;
  view.height = 48;
  return view;
}

struct Mesh {
  std::vector<double> vertices;
  std::vector<int32_t> faces;
  void Quad(const std::array<std::array<double, 3>, 4>& corners) {
    const int32_t base = static_cast<int32_t>(vertices.size() / 3);
    for (const auto& c : corners) vertices.insert(vertices.end(), c.begin(), c.end());
    faces.insert(faces.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
};

std::vector<float> Render(const Mesh& mesh, const PinholeView& view,
                          const std::array<double, 16>& cam_from_world = kIdentity) {
  std::vector<float> depth(static_cast<size_t>(view.width) * view.height, -1.0f);
  RenderMeshDepth(mesh.vertices.data(), static_cast<int64_t>(mesh.vertices.size() / 3),
                  mesh.faces.data(), static_cast<int64_t>(mesh.faces.size() / 3),
                  cam_from_world.data(), view, 0.05, depth.data());
  return depth;
}

// The z of the ray through pixel (i, j) where it meets the plane n . X = d (camera frame).
double RayPlaneDepth(const PinholeView& view, int i, int j, const std::array<double, 3>& n,
                     double d) {
  const double rx = (i - view.cx) / view.fx, ry = (j - view.cy) / view.fy;
  return d / (n[0] * rx + n[1] * ry + n[2]);
}

TEST(MeshDepth, AFrontoParallelPlaneCoversTheViewAtItsDistance) {
  Mesh mesh;
  mesh.Quad({{{-10, -10, 2}, {10, -10, 2}, {10, 10, 2}, {-10, 10, 2}}});
  for (float z : Render(mesh, View())) EXPECT_FLOAT_EQ(z, 2.0f);
}

TEST(MeshDepth, ATiltedPlaneGivesThePerspectiveCorrectDepth) {
  // The plane z = 2 + 0.5 x: n = (-0.5, 0, 1), d = 2. Linear interpolation of z in screen
  // space (not of 1/z) would be off by centimetres across this view.
  Mesh mesh;
  mesh.Quad({{{-3, -3, 0.5}, {3, -3, 3.5}, {3, 3, 3.5}, {-3, 3, 0.5}}});
  const PinholeView view = View();
  const std::vector<float> depth = Render(mesh, view);
  for (int j = 0; j < view.height; ++j)
    for (int i = 0; i < view.width; ++i)
      EXPECT_NEAR(depth[j * view.width + i], RayPlaneDepth(view, i, j, {-0.5, 0, 1}, 2), 1e-5)
          << i << "," << j;
}

TEST(MeshDepth, TheNearerSurfaceWinsWhateverTheFaceOrder) {
  const std::array<std::array<double, 3>, 4> near_quad = {
      {{-0.2, -0.2, 1.0}, {0.2, -0.2, 1.0}, {0.2, 0.2, 1.0}, {-0.2, 0.2, 1.0}}};
  const std::array<std::array<double, 3>, 4> far_quad = {
      {{-10, -10, 3}, {10, -10, 3}, {10, 10, 3}, {-10, 10, 3}}};
  Mesh near_first, far_first;
  near_first.Quad(near_quad);
  near_first.Quad(far_quad);
  far_first.Quad(far_quad);
  far_first.Quad(near_quad);
  const PinholeView view = View();
  const std::vector<float> a = Render(near_first, view), b = Render(far_first, view);
  EXPECT_EQ(a, b);
  EXPECT_FLOAT_EQ(a[23 * view.width + 31], 1.0f);  // the centre sees the small near quad
  EXPECT_FLOAT_EQ(a[0], 3.0f);                     // a corner sees past it

  // The face ids say which face won: faces 0-1 are the first quad, 2-3 the second.
  std::vector<float> depth(a.size());
  std::vector<int32_t> ids(a.size(), 7);
  RenderMeshDepth(far_first.vertices.data(), 8, far_first.faces.data(), 4, kIdentity.data(), view,
                  0.05, depth.data(), ids.data());
  EXPECT_EQ(depth, b);
  EXPECT_GE(ids[23 * view.width + 31], 2);  // the near quad, second in this mesh
  EXPECT_LE(ids[0], 1);
  Mesh behind;
  behind.Quad({{{-1, -1, -2}, {1, -1, -2}, {1, 1, -2}, {-1, 1, -2}}});
  RenderMeshDepth(behind.vertices.data(), 4, behind.faces.data(), 2, kIdentity.data(), view, 0.05,
                  depth.data(), ids.data());
  for (int32_t id : ids) EXPECT_EQ(id, -1);
}

TEST(MeshDepth, AFloorReachingBehindTheCameraIsClippedNotDropped) {
  // The floor y = 1 (y points down) from z = -5 (behind) to z = 20: every pixel below the
  // horizon (v > cy) meets it at z = fy / (v - cy).
  Mesh mesh;
  mesh.Quad({{{-30, 1, -5}, {30, 1, -5}, {30, 1, 20}, {-30, 1, 20}}});
  const PinholeView view = View();
  const std::vector<float> depth = Render(mesh, view);
  int floor_pixels = 0;
  for (int j = 0; j < view.height; ++j) {
    for (int i = 0; i < view.width; ++i) {
      const double expected = RayPlaneDepth(view, i, j, {0, 1, 0}, 1);
      const float got = depth[j * view.width + i];
      if (j < view.cy || expected > 20 || std::abs(i - view.cx) / view.fx * expected > 30) {
        EXPECT_EQ(got, 0.0f) << i << "," << j;
      } else {
        EXPECT_NEAR(got, expected, 1e-5 * expected) << i << "," << j;
        ++floor_pixels;
      }
    }
  }
  EXPECT_GT(floor_pixels, view.width * 20);
}

TEST(MeshDepth, SurfacesBehindTheCameraOrOffScreenLeaveZeros) {
  Mesh mesh;
  mesh.Quad({{{-1, -1, -2}, {1, -1, -2}, {1, 1, -2}, {-1, 1, -2}}});  // behind
  mesh.Quad({{{50, -1, 2}, {60, -1, 2}, {60, 1, 2}, {50, 1, 2}}});    // far to the right
  for (float z : Render(mesh, View())) EXPECT_EQ(z, 0.0f);
  // The same plane moved in front by the pose: cam_from_world translates z by +4.
  std::array<double, 16> forward = kIdentity;
  forward[11] = 4;
  Mesh front;
  front.Quad({{{-10, -10, -2}, {10, -10, -2}, {10, 10, -2}, {-10, 10, -2}}});
  for (float z : Render(front, View(), forward)) EXPECT_FLOAT_EQ(z, 2.0f);
}

TEST(MeshDepth, BadArgumentsAreNamed) {
  const std::vector<int32_t> faces = {0, 1, 7};
  PinholeView view = View();
  EXPECT_THROW(ValidateMeshDepthArgs(3, faces.data(), 1, view, 0.05), std::invalid_argument);
  const std::vector<int32_t> good = {0, 1, 2};
  EXPECT_NO_THROW(ValidateMeshDepthArgs(3, good.data(), 1, view, 0.05));
  EXPECT_THROW(ValidateMeshDepthArgs(3, good.data(), 1, view, 0.0), std::invalid_argument);
  view.fx = -1;
  EXPECT_THROW(ValidateMeshDepthArgs(3, good.data(), 1, view, 0.05), std::invalid_argument);
  try {
    ValidateMeshDepthArgs(3, faces.data(), 1, View(), 0.05);
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("face 0 names vertex 7 of 3"), std::string::npos);
  }
}

}  // namespace
}  // namespace glc::mesh
