#include "semfuse/sim/mesh.hpp"

#include <cmath>
#include <map>

namespace semfuse::sim {

void TriangleMesh::append(const TriangleMesh& other) {
  const int base = static_cast<int>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const auto& t : other.triangles) triangles.push_back(t + Eigen::Vector3i::Constant(base));
}

void TriangleMesh::transform(const geometry::SE3& T) {
  for (auto& v : vertices) v = T * v;
}

std::pair<Eigen::Vector3f, Eigen::Vector3f> TriangleMesh::bounds() const {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
  for (const auto& v : vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return {lo, hi};
}

double TriangleMesh::area() const {
  double a = 0;
  for (const auto& t : triangles) {
    a += 0.5 * (vertices[t[1]] - vertices[t[0]]).cross(vertices[t[2]] - vertices[t[0]]).norm();
  }
  return a;
}

TriangleMesh makeBox(const Eigen::Vector3f& s) {
  TriangleMesh m;
  const float x = 0.5f * s.x(), y = 0.5f * s.y(), z = s.z();
  m.vertices = {{-x, -y, 0}, {x, -y, 0}, {x, y, 0}, {-x, y, 0},
                {-x, -y, z}, {x, -y, z}, {x, y, z}, {-x, y, z}};
  m.triangles = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                 {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  return m;
}

TriangleMesh makeCylinder(float r, float h, int segments) {
  TriangleMesh m;
  for (int i = 0; i < segments; ++i) {
    const float a = 2.0f * static_cast<float>(M_PI) * i / segments;
    m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), 0.0f);
    m.vertices.emplace_back(r * std::cos(a), r * std::sin(a), h);
  }
  const int bottom = static_cast<int>(m.vertices.size());
  m.vertices.emplace_back(0, 0, 0);
  m.vertices.emplace_back(0, 0, h);
  for (int i = 0; i < segments; ++i) {
    const int j = (i + 1) % segments;
    m.triangles.emplace_back(2 * i, 2 * j, 2 * j + 1);
    m.triangles.emplace_back(2 * i, 2 * j + 1, 2 * i + 1);
    m.triangles.emplace_back(bottom, 2 * j, 2 * i);
    m.triangles.emplace_back(bottom + 1, 2 * i + 1, 2 * j + 1);
  }
  return m;
}

TriangleMesh makeEllipsoid(const Eigen::Vector3f& radii, int subdivisions) {
  TriangleMesh m;
  m.vertices = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                 {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      if (auto it = mid.find(key); it != mid.end()) return it->second;
      m.vertices.push_back((m.vertices[a] + m.vertices[b]).normalized());
      return mid[key] = static_cast<int>(m.vertices.size()) - 1;
    };
    std::vector<Eigen::Vector3i> next;
    for (const auto& t : m.triangles) {
      const int ab = midpoint(t[0], t[1]), bc = midpoint(t[1], t[2]), ca = midpoint(t[2], t[0]);
      next.insert(next.end(), {{t[0], ab, ca}, {ab, t[1], bc}, {ca, bc, t[2]}, {ab, bc, ca}});
    }
    m.triangles = std::move(next);
  }
  for (auto& v : m.vertices) v = v.cwiseProduct(radii);
  return m;
}

TriangleMesh makeGableRoof(const Eigen::Vector2f& s, float h) {
  TriangleMesh m;
  const float x = 0.5f * s.x(), y = 0.5f * s.y();
  m.vertices = {{-x, -y, 0}, {x, -y, 0}, {x, y, 0}, {-x, y, 0}, {-x, 0, h}, {x, 0, h}};
  m.triangles = {{0, 1, 5}, {0, 5, 4}, {2, 3, 4}, {2, 4, 5}, {1, 2, 5}, {3, 0, 4}, {0, 2, 1}, {0, 3, 2}};
  return m;
}

TriangleMesh makeExtrudedProfile(const std::vector<Eigen::Vector2f>& xz, float width) {
  TriangleMesh m;
  const int n = static_cast<int>(xz.size());
  const float y = 0.5f * width;
  Eigen::Vector2f centre = Eigen::Vector2f::Zero();
  for (const auto& p : xz) {
    m.vertices.emplace_back(p.x(), -y, p.y());  // 2 i: the side at -y
    m.vertices.emplace_back(p.x(), y, p.y());   // 2 i + 1: the side at +y
    centre += p / static_cast<float>(n);
  }
  const int front = 2 * n, back = 2 * n + 1;
  m.vertices.emplace_back(centre.x(), -y, centre.y());
  m.vertices.emplace_back(centre.x(), y, centre.y());
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    m.triangles.emplace_back(2 * i, 2 * j + 1, 2 * j);      // the band between the sides
    m.triangles.emplace_back(2 * i, 2 * i + 1, 2 * j + 1);
    m.triangles.emplace_back(front, 2 * i, 2 * j);           // the sides, as fans
    m.triangles.emplace_back(back, 2 * j + 1, 2 * i + 1);
  }
  return m;
}

TriangleMesh makeQuad(const Eigen::Vector2f& lo, const Eigen::Vector2f& hi, float z) {
  TriangleMesh m;
  m.vertices = {{lo.x(), lo.y(), z}, {hi.x(), lo.y(), z}, {hi.x(), hi.y(), z}, {lo.x(), hi.y(), z}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

geometry::SE3 placeAt(double x, double y, double z, double yaw_rad) {
  return geometry::SE3::fromYawPitchRoll(yaw_rad, 0, 0, {x, y, z});
}

}  // namespace semfuse::sim
