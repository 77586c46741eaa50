// Argument checks of the aligner's pyramid, shared by both backends.
#include "align/pyramid.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace glc::align {

void ValidatePyramid(const PyramidSource& source, const std::vector<PyramidPlanes>& levels,
                     float depth_jump) {
  if (source.color == nullptr || source.depth == nullptr)
    throw std::invalid_argument("pyramid: the source needs colour and depth");
  if (source.premultiplied && source.alpha == nullptr)
    throw std::invalid_argument("pyramid: a premultiplied (rendered) source needs its alpha");
  if (!std::isfinite(depth_jump) || depth_jump <= 0.0f)
    throw std::invalid_argument("pyramid: depth_jump must be finite and > 0, got " +
                                std::to_string(depth_jump));
  if (levels.empty()) throw std::invalid_argument("pyramid: at least one level");
  for (size_t l = 0; l < levels.size(); ++l) {
    const PyramidPlanes& level = levels[l];
    const std::string name = "pyramid: level " + std::to_string(l);
    if (level.width < 1 || level.height < 1)
      throw std::invalid_argument(name + " is empty (" + std::to_string(level.width) + "x" +
                                  std::to_string(level.height) + ")");
    if (l > 0 &&
        (level.width != levels[l - 1].width / 2 || level.height != levels[l - 1].height / 2))
      throw std::invalid_argument(name + " must be half the size of level " +
                                  std::to_string(l - 1));
    if (level.intensity == nullptr || level.depth == nullptr)
      throw std::invalid_argument(name + " needs intensity and depth planes");
    if ((level.alpha != nullptr) != (source.alpha != nullptr))
      throw std::invalid_argument(name + " must have an alpha plane exactly when the source does");
    if (l == 0 && level.alpha != source.alpha)
      throw std::invalid_argument("pyramid: level 0's alpha is the source's alpha");
    if ((level.grad_x == nullptr) != (level.grad_y == nullptr))
      throw std::invalid_argument(name + ": grad_x and grad_y together or neither");
  }
}

}  // namespace glc::align
