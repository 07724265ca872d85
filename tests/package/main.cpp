// Uses the installed semfuse package: exits 0 only when the pieces work together.
#include <cmath>
#include <iostream>

#include "semfuse/core/label_space.hpp"
#include "semfuse/core/log_prob.hpp"
#include "semfuse/geometry/spherical_projection.hpp"

int main() {
  const auto space = semfuse::core::LabelSpace::semfuse15();
  float prior[2] = {std::log(0.9f), std::log(0.1f)};
  const float obs[2] = {std::log(0.2f), std::log(0.8f)};
  semfuse::core::bayesUpdateLog(prior, obs, 2);
  const semfuse::geometry::SphericalProjection proj;
  const auto px = proj.pixelOf({10.0f, 0.0f, 0.0f});
  const bool ok = space.size() == 15 && std::abs(std::exp(prior[0]) - 0.18f / 0.26f) < 1e-5f &&
                  px && px->u == 512 && px->v == 64;
  std::cout << "semfuse package consumer: " << (ok ? "ok" : "FAILED") << "\n";
  return ok ? 0 : 1;
}
