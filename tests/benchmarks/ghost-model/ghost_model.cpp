// Offline communication model: partition a scene into P parts exactly as a P-rank run would
// (partition_for_parts = what rank 0 computes) and count, per part, the owned points, the
// ghost points (family members owned elsewhere: what one u exchange receives), the neighbour
// parts (messages) and the boundary points (owned points with a ghost in their family). No MPI
// ranks needed, no bonds stored (a cell list finds family members), so plates of a few million
// points fit. Rigid points every rank ghosts for the contact pass are not counted (a pile adds
// its few thousand points to every rank).
//
//   icepd_ghost_model SCENE.yaml P1 [P2 ...] [--set key=value]...
//
// prints one CSV line per P: parts,points,method,ghost_max,ghost_mean,neighbours_max,
// boundary_mean,owned_mean,imbalance.
#include "icepd/domain/discretization.hpp"
#include "icepd/domain/partition.hpp"
#include "icepd/scene/scene.hpp"

#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <numeric>
#include <set>
#include <string>
#include <vector>

using namespace icepd;

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int status = 0;
  try {
    std::string path;
    std::vector<int> parts;
    std::vector<std::string> overrides;
    for (int a = 1; a < argc; ++a) {
      const std::string arg = argv[a];
      if (arg == "--set" && a + 1 < argc)
        overrides.emplace_back(argv[++a]);
      else if (path.empty())
        path = arg;
      else
        parts.push_back(std::atoi(arg.c_str()));
    }
    if (path.empty() || parts.empty()) {
      std::fprintf(stderr, "usage: icepd_ghost_model SCENE.yaml P1 [P2 ...] [--set k=v]...\n");
      MPI_Finalize();
      return 2;
    }
    const Scene scene = load_scene(path, overrides);
    const PointCloud cloud = discretize(scene);
    const double delta = scene.horizon();
    const double reach2 = family_reach2(scene);
    const CellGrid grid(cloud.position.data(), cloud.size, delta * (1.0 + 1e-8));
    std::printf("parts,points,method,ghost_max,ghost_mean,neighbours_max,boundary_mean,"
                "owned_mean,imbalance\n");
    for (int np : parts) {
      PartitionStats stats;
      const std::vector<int> owner = partition_for_parts(scene, cloud, np, &stats);
      // Points grouped by part; stamp[q] = last part that counted q as its ghost.
      std::vector<long> order(static_cast<std::size_t>(cloud.size));
      std::iota(order.begin(), order.end(), 0L);
      std::stable_sort(order.begin(), order.end(),
                       [&](long a, long b) { return owner[a] < owner[b]; });
      std::vector<int> stamp(static_cast<std::size_t>(cloud.size), -1);
      std::vector<long> ghosts(static_cast<std::size_t>(np), 0),
          boundary(static_cast<std::size_t>(np), 0);
      std::vector<std::set<int>> neighbours(static_cast<std::size_t>(np));
      for (long p : order) {
        const int r = owner[p];
        const int b = cloud.body[p];
        if (scene.bodies[b].rigid) continue;
        const double* xi = cloud.x(p);
        bool is_boundary = false;
        grid.for_each_near(xi, 1, [&](long q) {
          if (q == p || cloud.body[q] != b || owner[q] == r) return;
          const double* xj = cloud.x(q);
          const double d0 = xj[0] - xi[0], d1 = xj[1] - xi[1], d2 = xj[2] - xi[2];
          if (d0 * d0 + d1 * d1 + d2 * d2 > reach2) return;
          is_boundary = true;
          if (stamp[q] != r) {
            stamp[q] = r;
            ++ghosts[r];
            neighbours[r].insert(owner[q]);
          }
        });
        if (is_boundary) ++boundary[r];
      }
      const double mean_ghost =
          static_cast<double>(std::accumulate(ghosts.begin(), ghosts.end(), 0L)) / np;
      const double mean_boundary =
          static_cast<double>(std::accumulate(boundary.begin(), boundary.end(), 0L)) / np;
      std::size_t nb_max = 0;
      for (const auto& s : neighbours) nb_max = std::max(nb_max, s.size());
      const long owned_max =
          *std::max_element(stats.points_per_rank.begin(), stats.points_per_rank.end());
      const double owned_mean = static_cast<double>(cloud.size) / np;
      std::printf("%d,%ld,%s,%ld,%.1f,%zu,%.1f,%.1f,%.4f\n", np, cloud.size,
                  stats.method == PartitionMethod::Points ? "points" : "cells",
                  *std::max_element(ghosts.begin(), ghosts.end()), mean_ghost, nb_max,
                  mean_boundary, owned_mean, static_cast<double>(owned_max) / owned_mean);
      std::fflush(stdout);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "icepd_ghost_model: %s\n", e.what());
    status = 1;
  }
  MPI_Finalize();
  return status;
}
