#pragma once
/// Triangle meshes of the procedural worlds: a few primitives, transformed and appended.

#include <Eigen/Core>
#include <vector>

#include "semfuse/geometry/se3.hpp"

namespace semfuse::sim {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;  ///< counter-clockwise seen from outside

  void append(const TriangleMesh& other);
  /// Applies T to every vertex (the mesh then lives in T's target frame).
  void transform(const geometry::SE3& T);
  bool empty() const { return triangles.empty(); }
  /// Axis-aligned bounds (min, max).
  std::pair<Eigen::Vector3f, Eigen::Vector3f> bounds() const;
  /// Total surface area, m^2.
  double area() const;
};

/// A box with the given size, its bottom centre at the origin (z from 0 to size.z).
TriangleMesh makeBox(const Eigen::Vector3f& size);
/// A vertical cylinder, bottom centre at the origin, closed at both ends.
TriangleMesh makeCylinder(float radius, float height, int segments = 12);
/// An ellipsoid centred at the origin (a subdivided octahedron).
TriangleMesh makeEllipsoid(const Eigen::Vector3f& radii, int subdivisions = 2);
/// A gable roof (triangular prism) over a footprint of size.x by size.y, ridge along x,
/// eaves at z = 0 and the ridge at z = height.
TriangleMesh makeGableRoof(const Eigen::Vector2f& size, float height);
/// A horizontal rectangle at height z with normal +z.
/// A side profile in the x-z plane (counter-clockwise seen from -y, star-shaped about its
/// vertices' mean) extruded over y in [-width / 2, width / 2]; outward normals.
TriangleMesh makeExtrudedProfile(const std::vector<Eigen::Vector2f>& xz, float width);
TriangleMesh makeQuad(const Eigen::Vector2f& min, const Eigen::Vector2f& max, float z);

/// A pose on the ground: translation (x, y, z) and yaw about z.
geometry::SE3 placeAt(double x, double y, double z, double yaw_rad = 0.0);

}  // namespace semfuse::sim
