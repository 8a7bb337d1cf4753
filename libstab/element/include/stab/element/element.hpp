// SPDX-License-Identifier: MIT
#pragma once
/// Element kernels: everything stab computes for one tetrahedron in isolation.
///
/// Why one header of small free functions: the bake calls them once per element, the runtime
/// calls the constraint and rotation kernels every step and the geometry/stiffness kernels again
/// after a cut; all of them are pure functions of a tet's four corners, so they share nothing but
/// Eigen. Conventions (docs/shape-classes.md): SI units; corners x0..x3 of a positively oriented
/// tet satisfy (x1-x0)·((x2-x0)×(x3-x0)) > 0; degrees of freedom are ordered node by node
/// (x0.x, x0.y, x0.z, x1.x, ...); local edges are numbered as in `edge_nodes`.

#include <array>
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "stab/core/types.hpp"

namespace stab::element {

/// The element kernels' 3-vector, for their math only. Plain-data APIs (the mesh, the model,
/// the runtime's headers) use stab::Vec3d, a std::array (stab/core/types.hpp), and convert at
/// the kernel's edge.
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12 = Eigen::Matrix<double, 12, 12>;
/// The four corners of a tet, one per column (3 × 4).
using Corners = Eigen::Matrix<double, 3, 4>;

/// Local edge e joins corners edge_nodes[e][0] and edge_nodes[e][1].
inline constexpr int edge_nodes[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
/// The edge opposite local edge e (shares no corner with it).
inline constexpr int opposite_edge[6] = {5, 4, 3, 2, 1, 0};
/// Face i is the face opposite corner i; its corners in increasing order.
inline constexpr int face_corners[4][3] = {{1, 2, 3}, {0, 2, 3}, {0, 1, 3}, {0, 1, 2}};
/// The three local edges of face i (the edges that do not touch corner i).
inline constexpr int face_edges[4][3] = {{3, 4, 5}, {1, 2, 5}, {0, 2, 4}, {0, 1, 3}};

// ---------------------------------------------------------------------------------------------
// Geometry

/// Signed volume (m³): positive for a positively oriented tet.
double signed_volume(const Corners& x);

/// Measures of one tet. Angles in radians.
struct Geometry {
    double volume = 0;                    ///< signed volume, m³
    std::array<double, 6> edge_length{};  ///< m, by local edge
    std::array<double, 6> dihedral{};     ///< interior dihedral angle at each local edge, rad
    std::array<double, 4> height{};       ///< distance of corner i to the plane of the opposite face, m
    double min_dihedral = 0;              ///< rad
    double max_dihedral = 0;              ///< rad
    double edge_ratio = 0;                ///< shortest / longest edge, in (0, 1]
    std::array<double, 4> face_area{};    ///< area of the face opposite corner i, m²
};

/// All measures of a tet, computed so that cancellation in near-degenerate tets stays bounded
/// (face normals from cross products of edges leaving one corner, dihedrals via atan2 of
/// |n1×n2| and n1·n2, heights |6V| / |cross product of the opposite face's edges|). Never throws:
/// a flat tet has zero heights, a collapsed face also a zero face area.
Geometry measure(const Corners& x);

// ---------------------------------------------------------------------------------------------
// Stiffness, mass, modal bound

/// Isotropic elasticity matrix D (6 × 6, Voigt order xx, yy, zz, yz, xz, xy with engineering
/// shear strains), Pa.
Eigen::Matrix<double, 6, 6> elasticity_matrix(const Material& material);

/// Gradients of the four linear shape functions (4 × 3, row i = ∇N_i, 1/m) of the tet at rest.
/// Sum of the rows is zero. Throws stab::Exception for a tet of zero volume.
Eigen::Matrix<double, 4, 3> shape_gradients(const Corners& x);

/// Element stiffness Ke = Ve Beᵀ D Be (12 × 12, N/m), symmetric positive semi-definite with
/// exactly six zero eigenvalues for a non-degenerate tet; Ve = |signed volume|, so an inverted
/// rest tet gets the stiffness of its mirror image. Exactly symmetric. Throws stab::Exception for a
/// tet of zero volume.
Mat12 stiffness(const Corners& x, const Material& material);

/// Lumped mass of one corner: ρ Ve / 4 (kg). Pass |Ve| (Geometry::volume is signed).
inline double corner_mass(double volume, double density) { return 0.25 * density * volume; }

/// Largest eigenvalue of a symmetric 12 × 12 matrix: Eigen's SelfAdjointEigenSolver, eigenvalues
/// only (Householder tridiagonalisation and implicit QR). A dense solver, not Spectra: at n = 12
/// a Lanczos method needs on the order of n dense products (n² each) plus re-orthogonalisation
/// and restarts, about the work of the dense solve with more overhead and a convergence
/// tolerance instead of a backward-stable result. ~4 µs per call; for a Ke prefer
/// `stiffness_lambda_max`, which is exact and about 6× faster (docs/shape-classes.md, Cost).
double lambda_max(const Mat12& k);

/// λmax(Ke) of `stiffness(x, material)` without forming or decomposing the 12 × 12 matrix (N/m),
/// exact up to rounding: in the eigenbasis of S = Σi ∇Ni ∇Niᵀ the non-zero spectrum of Ke is
/// the three shear values Ve μ (si + sj) and the spectrum of the 3 × 3 matrix
/// Ve (λ wwᵀ + 2μ diag(s)), w = √s (derivation in docs/shape-classes.md). Two 3 × 3 Jacobi
/// solves: the bake's route for every element. Throws stab::Exception for a degenerate tet.
double stiffness_lambda_max(const Corners& x, const Material& material);

/// Element bound ω²e = λmax(Ke) / me (1/s²) straight from the corners, through
/// `stiffness_lambda_max` and me = ρ|Ve|/4. Equal to `omega2_bound(stiffness(x, m), me)`.
double omega2_bound(const Corners& x, const Material& material);

/// Element bound ω²e = λmax(Ke) / me (1/s²). Rigorous upper bound of λmax(M⁻¹K) over a mesh
/// when me is the element's own corner mass (docs/shape-classes.md).
inline double omega2_bound(const Mat12& k, double me) { return lambda_max(k) / me; }

/// Critical step of one element: c / √ω² (s).
inline double critical_step(double omega2, double stability_radius) {
    return stability_radius / std::sqrt(omega2);
}

// ---------------------------------------------------------------------------------------------
// Modal filter (paper eq. 10)

/// Result of clamping a stiffness matrix's spectrum.
struct Filtered {
    Mat12 stiffness;         ///< K'e = Φ Λ' Φᵀ, N/m
    Vec12 eigenvalues;       ///< Λ of Ke, ascending, N/m
    Mat12 eigenvectors;      ///< Φ, orthonormal columns matching `eigenvalues`
    int clamped_modes = 0;   ///< eigenvalues that were above the limit
    bool reclamped = false;  ///< the rest-shape overload found K' to be rounding noise and clamped it again
};

/// Clamp every eigenvalue of `k` above `lambda_limit` (N/m; me·(c/Δt)² for the element bound) to
/// `lambda_limit`; all other eigenpairs are left unchanged, and the six smallest (the rigid modes
/// of a Ke, zero up to rounding) are never clamped. Throws stab::Exception unless the limit is > 0.
/// Symmetric by construction (the result is symmetrised exactly); the eigenvalues of K' are at
/// most the limit up to rounding of size ε·λmax(Ke).
Filtered filter_stiffness(const Mat12& k, double lambda_limit);

/// The same, robust where double precision cannot resolve the element: when the rounding of
/// the clamp (64 ε λmax(Ke)) exceeds 10⁻³ × the limit (λmax(Ke) / limit above ~7·10¹⁰, e.g. a
/// 10⁻¹² L³ sliver at a large step), the retained modes of K' are rounding noise that can stand
/// far above the limit. Then the exact rigid motions of `rest` are projected out, the
/// spectrum is clamped again and `reclamped` is set: the eigenvalues of K' are ≤ the limit up
/// to ε × the limit and its rigid motions are exact. Otherwise bit for bit the plain filter.
Filtered filter_stiffness(const Mat12& k, double lambda_limit, const Corners& rest);

// ---------------------------------------------------------------------------------------------
// Shape classes and constraint choice (docs/shape-classes.md)

/// Thresholds of the classification rule. The rule and its thresholds are documented in
/// docs/shape-classes.md.
struct ClassifyThresholds {
    double short_edge_ratio = 0.25;    ///< an edge is short below this fraction of the longest edge
    double flat_dihedral_deg = 150.0;  ///< a dihedral above this (deg) is near 180°
    double sharp_dihedral_deg = 20.0;  ///< a dihedral below this (deg) is near 0°
    double small_size_ratio = 0.25;    ///< well-shaped but longest edge below this × typical edge: small
};

/// Geometric class of a tet. `typical_edge` (m) is the mesh's typical edge length (the median
/// of the elements' mean edge lengths); pass 0 to never classify as `small`.
ShapeClass classify(const Geometry& g, double typical_edge, const ClassifyThresholds& t = {});

/// The constraint rule of the paper (section 5): which constraints rigidify a filtered element of
/// class `c` with `clamped_modes` clamped modes.
ConstraintKind constraint_kind_for(ShapeClass c, int clamped_modes);

/// Local constraints of one element: local edges, the cap's apex corner.
struct LocalConstraints {
    ConstraintKind kind = ConstraintKind::none;
    std::array<int, 6> edges{};  ///< local edge indices, the first `edge_count` used
    int edge_count = 0;
    int apex = -1;  ///< shortest_height: the corner whose height is kept
};

/// Concrete constraints for kind `k` on a tet with geometry `g`.
LocalConstraints local_constraints(ConstraintKind k, const Geometry& g);

// ---------------------------------------------------------------------------------------------
// Constraint functions (paper eqs. 11, 12) and their gradients

/// Edge: C = |y−x|² − l0² (m²). Writes ∂C/∂x, ∂C/∂y when the pointers are non-null.
double edge_constraint(const Vec3& x, const Vec3& y, double l0_squared, Vec3* dx, Vec3* dy);

/// Height of apex w over face (x,y,z): C = ((y−x)×(z−x)·(w−x))² / |(y−x)×(z−x)|² − h0² (m²).
/// Writes the four gradients (x, y, z, w order) when `grad` is non-null. A collapsed base
/// (x, y, z collinear) has no height: C = −h0² and zero gradients.
double height_constraint(const Vec3& x, const Vec3& y, const Vec3& z, const Vec3& w, double h0_squared,
                         std::array<Vec3, 4>* grad);

/// Volume: C = 6 V(x) − 6 V0 (m³). Writes the four gradients when `grad` is non-null.
double volume_constraint(const Vec3& x0, const Vec3& x1, const Vec3& x2, const Vec3& x3, double six_v0,
                         std::array<Vec3, 4>* grad);

// ---------------------------------------------------------------------------------------------
// Rotation extraction for warped stiffness

/// Rotation part of a deformation gradient F by the iterative method of Müller et al. 2016
/// ("A robust method to extract the rotational part of deformations"), warm-started from `q`,
/// which is updated in place: the rotation R maximising tr(Rᵀ F), so F = R S with S symmetric
/// (positive semi-definite unless F is inverted). Robust for degenerate and inverted F; always
/// leaves a unit quaternion (a zero or non-finite `q` restarts from the identity, a zero or
/// non-finite F keeps the last rotation). Near the answer it takes Newton steps, so a warm start
/// needs one to three of the `max_iterations` ascent steps; a cold start converges within the
/// default 20 for stretches between 0.3 and 3 (tests/element/test_rotation.cpp).
void extract_rotation(const Mat3& f, Eigen::Quaterniond& q, int max_iterations = 20);

}  // namespace stab::element
