// Depth of a triangle mesh seen by a pinhole camera: a z-buffer rasteriser on the CPU, for the
// peers' mesh depth L1 (the reconstructed and the ground-truth mesh rendered from the same
// virtual views). Evaluation only: no gradients, no CUDA backend.
//
// Conventions as the Gaussian rasterizer's (csrc/raster/raster_impl.h): OpenCV camera
// (x right, y down, z forward), pixel (i, j)'s centre at u = i, v = j; depth is the camera z
// of the nearest surface, 0 where no triangle covers the pixel centre.
//
// Per triangle: the vertices in camera coordinates are clipped against the plane z = near
// (a triangle crossing it becomes a polygon of up to four vertices, drawn as a fan), projected,
// and every pixel centre inside the projected triangle (edge functions, both windings, edges
// inclusive) takes the perspective-correct depth: 1/z is affine in screen space, so
//   1/z(p) = b0/z0 + b1/z1 + b2/z2   with (b0, b1, b2) the screen-space barycentrics of p.
#pragma once

#include <cstdint>

namespace glc::mesh {

struct PinholeView {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

// Throws std::invalid_argument naming what is wrong (sizes, focal lengths, near, a face index
// outside the vertices).
void ValidateMeshDepthArgs(int64_t vertex_count, const int32_t* faces, int64_t face_count,
                           const PinholeView& view, double near);

// vertices (V, 3) float64 world coordinates; faces (F, 3) int32 vertex indices;
// cam_from_world (4, 4) float64 row-major; depth (height, width) float32, written whole;
// face_ids (height, width) int32 or nullptr: the index of the face that gave each pixel its
// depth, -1 where none (which faces a camera sees, for culling a ground-truth mesh).
void RenderMeshDepth(const double* vertices, int64_t vertex_count, const int32_t* faces,
                     int64_t face_count, const double* cam_from_world, const PinholeView& view,
                     double near, float* depth, int32_t* face_ids = nullptr);

}  // namespace glc::mesh
