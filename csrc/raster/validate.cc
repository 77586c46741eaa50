#include <cmath>

#include "common/check.h"
#include "raster/raster.h"

namespace glc::raster {

template <typename T>
void ValidateCamera(const Camera<T>& camera) {
  GLC_CHECK_ARG(camera.width > 0 && camera.height > 0, "width and height must be > 0, got ",
                camera.width, " x ", camera.height);
  GLC_CHECK_ARG(
      std::isfinite(camera.fx) && std::isfinite(camera.fy) && camera.fx > 0 && camera.fy > 0,
      "K: focal lengths must be finite and > 0, got fx=", camera.fx, " fy=", camera.fy);
  GLC_CHECK_ARG(std::isfinite(camera.cx) && std::isfinite(camera.cy),
                "K: principal point must be finite");
  for (const T value : camera.cam_from_world)
    GLC_CHECK_ARG(std::isfinite(value), "cam_from_world must be finite");
}

template void ValidateCamera<float>(const Camera<float>&);
template void ValidateCamera<double>(const Camera<double>&);

}  // namespace glc::raster
