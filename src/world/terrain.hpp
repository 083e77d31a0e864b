// The ground's shape and where a foot point meets it.
//
// Python counterpart: hopperpin/world/terrain.py (Terrain.locate), the readable
// reference, where the rule at faces and corners is documented. The polyline
// itself comes from Python (hopperpin.world.terrain.polyline). Same operations.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "generated/seam.hpp"  // kSearchMargin

namespace hopperpin {

struct TerrainContact {
  double distance, n_x, n_z, c_x, c_z;
};

class Terrain {
 public:
  Terrain() : Terrain({-1.0, 1.0}, {0.0, 0.0}) {}
  Terrain(std::vector<double> xs, std::vector<double> zs) : xs_(std::move(xs)), zs_(std::move(zs)) {
    const std::size_t n = xs_.size() - 1;
    for (std::size_t i = 0; i < n; ++i) {
      const double dx = xs_[i + 1] - xs_[i], dz = zs_[i + 1] - zs_[i];
      const double length = std::sqrt(dx * dx + dz * dz);
      const double tx = dx / length, tz = dz / length;
      segments_.push_back({tx, tz, -tz, tx, length});
      upper_.push_back(std::max(xs_[i], xs_[i + 1]));
    }
  }

  double height(double x) const {
    const std::size_t last_vertex = xs_.size() - 1;
    long i = static_cast<long>(std::upper_bound(xs_.begin(), xs_.end(), x) - xs_.begin()) - 1;
    i = std::min(std::max(i, 0L), static_cast<long>(last_vertex) - 1);
    while (xs_[i + 1] == xs_[i] && i + 1 < static_cast<long>(last_vertex)) ++i;
    return zs_[i] + (zs_[i + 1] - zs_[i]) * (x - xs_[i]) / (xs_[i + 1] - xs_[i]);
  }

  TerrainContact locate(double x, double z) const {
    const long last = static_cast<long>(segments_.size()) - 1;
    long first = static_cast<long>(
        std::lower_bound(upper_.begin(), upper_.end(), x - kSearchMargin) - upper_.begin());
    first = std::min(first, last);
    const bool inside = z < height(x);
    bool found = false;
    TerrainContact best{};
    double best_key = -std::numeric_limits<double>::infinity();
    const double inf = std::numeric_limits<double>::infinity();
    for (long i = first; i <= last && xs_[i] <= x + kSearchMargin; ++i) {
      const Segment& g = segments_[i];
      const double ax = xs_[i], az = zs_[i];
      const double px = x - ax, pz = z - az;
      double s = px * g.tx + pz * g.tz;
      const double lo = i == 0 ? -inf : 0.0;
      const double hi = i == last ? inf : g.length;
      if (inside) {
        if (lo <= s && s <= hi) {
          const double h = px * g.nx + pz * g.nz;
          if (h > best_key) {
            best_key = h;
            best = {h, g.nx, g.nz, ax + s * g.tx, az + s * g.tz};
            found = true;
          }
        }
      } else {
        s = std::min(std::max(s, lo), hi);
        const double cx = ax + s * g.tx, cz = az + s * g.tz;
        const double dx = x - cx, dz = z - cz;
        const double d = std::sqrt(dx * dx + dz * dz);
        if (-d > best_key) {
          best_key = -d;
          if ((lo < s && s < hi) || d == 0.0) {
            best = {dx * g.nx + dz * g.nz, g.nx, g.nz, cx, cz};
          } else {
            best = {d, dx / d, dz / d, cx, cz};
          }
          found = true;
        }
      }
    }
    if (!found) {
      const double h = height(x);
      return {z - h, 0.0, 1.0, x, h};
    }
    return best;
  }

 private:
  struct Segment {
    double tx, tz, nx, nz, length;
  };
  std::vector<double> xs_, zs_;
  std::vector<Segment> segments_;
  std::vector<double> upper_;
};

}  // namespace hopperpin
