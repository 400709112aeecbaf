#pragma once
/// Geometry types shared by the authoring tool and the evolver: points, triangle surfaces, tet meshes.
/// Units are metres; +y is up, the ground is y = 0 in the evolver.
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace softgait {

/// A point or vector in model coordinates (double precision).
struct Vec3 {
  double x = 0, y = 0, z = 0;
  double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  friend Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
  friend Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
  friend Vec3 operator*(Vec3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
  friend Vec3 operator*(double s, Vec3 a) { return a * s; }
  friend Vec3 operator/(Vec3 a, double s) { return {a.x / s, a.y / s, a.z / s}; }
  friend bool operator==(Vec3 a, Vec3 b) { return a.x == b.x && a.y == b.y && a.z == b.z; }
  friend bool operator!=(Vec3 a, Vec3 b) { return !(a == b); }
  Vec3& operator+=(Vec3 b) { x += b.x; y += b.y; z += b.z; return *this; }
  Vec3& operator-=(Vec3 b) { x -= b.x; y -= b.y; z -= b.z; return *this; }
};

inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
inline bool is_finite(Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }

/// Axis-aligned bounding box.
struct Box3 {
  Vec3 lo{}, hi{};
  Vec3 size() const { return hi - lo; }
  Vec3 centre() const { return (lo + hi) * 0.5; }
  double diagonal() const { return norm(hi - lo); }
};
/// Bounding box of #P points (all zero for an empty list).
Box3 bounding_box(const std::vector<Vec3>& points);

/// A plane {p : dot(normal, p) = offset}, normal of unit length.
struct Plane {
  Vec3 normal{0, 0, 1};
  double offset = 0;
  /// Mirror image of p across the plane.
  Vec3 reflect(Vec3 p) const { return p - normal * (2.0 * (dot(normal, p) - offset)); }
  double signed_distance(Vec3 p) const { return dot(normal, p) - offset; }
  bool operator==(const Plane& o) const {
    return normal.x == o.normal.x && normal.y == o.normal.y && normal.z == o.normal.z && offset == o.offset;
  }
};

/// A triangle surface: #V x 3 positions and #F x 3 vertex indices, counter-clockwise seen from outside.
struct SurfaceMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> faces;
};

/// A tetrahedral mesh: #V x 3 positions and #T x 4 vertex indices, each tet positively oriented
/// (signed_volume > 0: (b-a)·((c-a)×(d-a)) > 0).
struct TetMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 4>> tets;
};

/// Six times the signed volume of tet (a, b, c, d); positive when positively oriented.
inline double tet_volume6(Vec3 a, Vec3 b, Vec3 c, Vec3 d) { return dot(b - a, cross(c - a, d - a)); }

/// Total volume of a tet mesh (sum of signed tet volumes).
double volume(const TetMesh& mesh);
/// Volume enclosed by a closed, outward-oriented surface (divergence theorem).
double volume(const SurfaceMesh& mesh);
/// Boundary of a tet mesh: the faces used by exactly one tet, oriented outward, with the vertices
/// renumbered compactly. `surface_to_tet` (optional) receives #Vs indices into mesh.vertices.
SurfaceMesh boundary_surface(const TetMesh& mesh, std::vector<int>* surface_to_tet = nullptr);
/// Indices of tet-mesh vertices that lie on the boundary, ascending.
std::vector<int> boundary_vertices(const TetMesh& mesh);
/// Smallest dihedral angle over all tets, in degrees (180 for an empty mesh).
double min_dihedral_angle_deg(const TetMesh& mesh);
/// Mean edge length over all unique tet edges (0 for an empty mesh).
double mean_edge_length(const TetMesh& mesh);

}  // namespace softgait
