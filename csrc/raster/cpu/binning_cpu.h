// Projection and tile binning shared by the CPU forward, backward and statistics passes.
#pragma once

#include "raster/raster.h"

namespace glc::raster::cpu {

// Fills state->camera, projected, tile_offsets and tile_gaussians. Each tile's list holds the
// Gaussians whose tile rectangle contains it, in increasing depth (ties: lower index).
template <typename T>
void ProjectAndBin(const GaussianParams<T>& gaussians, const Camera<T>& camera, int workers,
                   ForwardState<T>* state);

// Pixel rectangle [x0, x1) x [y0, y1) of a tile.
struct TilePixels {
  int x0, y0, x1, y1;
};

template <typename T>
TilePixels PixelsOfTile(const Camera<T>& camera, int64_t tile) {
  const int tiles_x = camera.TilesX();
  const int tx = static_cast<int>(tile % tiles_x), ty = static_cast<int>(tile / tiles_x);
  TilePixels p;
  p.x0 = tx * kTileSize;
  p.y0 = ty * kTileSize;
  p.x1 = p.x0 + kTileSize < camera.width ? p.x0 + kTileSize : camera.width;
  p.y1 = p.y0 + kTileSize < camera.height ? p.y0 + kTileSize : camera.height;
  return p;
}

}  // namespace glc::raster::cpu
