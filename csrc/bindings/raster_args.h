// The rasterizer's arguments as both backends' bindings receive them (one convention, see
// tensor_arg.h): Gaussians as (means, quats_wxyz, log_scales, opacity_logits, colors), images
// as (color, depth, depth_sq, alpha), gradients as (means, quats_wxyz, log_scales,
// opacity_logits, colors, cam_from_world, background), statistics as (total_weight,
// dominated_pixels, depth_error_sum, dominated_valid); the camera as cam_from_world (4, 4),
// (fx, fy, cx, cy), width, height.
#pragma once

#include <array>

#include "bindings/tensor_arg.h"
#include "raster/raster.h"

namespace glc::bindings {

using GaussianArgs = std::array<MaybeTensor, 5>;  // colors may be None (statistics)
using ImageArgs = std::array<MaybeTensor, 4>;
using GradArgs = std::array<MaybeTensor, 7>;
using StatsArgs = std::array<MaybeTensor, 4>;
using Intrinsics = std::array<float, 4>;  // fx, fy, cx, cy

raster::GaussianParams<float> GaussiansFrom(TensorChecker& check, const GaussianArgs& args,
                                            bool need_colors);
// The camera for image sizes and intrinsics; its pose from `cam_from_world_host` when given
// (CPU backend), the identity otherwise (CUDA reads the pose on the device).
raster::Camera<float> CameraFrom(const Intrinsics& fx_fy_cx_cy, int width, int height,
                                 const float* cam_from_world_host);
raster::Images<float> ImagesFrom(TensorChecker& check, const ImageArgs& args, int width,
                                 int height);
raster::ImageGrads<float> ImageGradsFrom(TensorChecker& check, const ImageArgs& args, int width,
                                         int height);
raster::Grads<float> GradsFrom(TensorChecker& check, const GradArgs& args, int64_t count);
raster::Stats<float> StatsFrom(TensorChecker& check, const StatsArgs& args, int64_t count);

}  // namespace glc::bindings
