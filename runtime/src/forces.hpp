// SPDX-License-Identifier: MIT
#pragma once
// Internal elastic forces: the hot loop of the runtime.
//
// Why this shape: at 10⁵ tets a step has a budget of a few milliseconds, so the unfiltered
// elements are stored as a structure of arrays in blocks of `lanes` elements (shape-function
// gradients, volume, warm-start quaternion, corner indices) and processed with GCC vector
// types, one element per lane, with no branch in the arithmetic (Newton and fallback rotation
// steps are blended). The kernel is compiled twice, for the x86-64 baseline and for AVX2+FMA,
// and picked at run time, so the binary stays portable (STAB_NATIVE builds for the host only).
// Forces are matrix-free: f_i = −V R σ(sym(RᵀF) − I) ∇N_i is exactly −R Ke (Rᵀx − x0) for
// linear elasticity. The few filtered elements use their stored K'e, scalar (with the implicit
// treatment, whose stored matrix is the elastic Ke, the same matrix-free product).
//
// Rotation: R is kept as a unit quaternion per element and refined each step from the last
// one by `iterations` Newton steps on skew(RᵀF) = 0 (the polar condition), falling back to the
// step of Müller et al. 2016 where the Newton matrix is not safely positive definite
// (inverted or degenerate F). The fallback and the warm start make it robust; the Newton
// step makes one iteration per step enough for smooth motion.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace stab::runtime::detail {

inline constexpr int lanes = 4;

/// Unfiltered elements in blocks of `lanes`; padding lanes have zero volume and node 0.
struct ElementBlocks {
    std::size_t block_count = 0;
    std::vector<std::int32_t> nodes;    ///< blocks × 4 corners × lanes
    std::vector<double> grad;           ///< blocks × 9 (∇N1, ∇N2, ∇N3; x,y,z) × lanes, 1/m
    std::vector<double> volume;         ///< blocks × lanes, m³
    std::vector<double> quat;           ///< blocks × 4 (w,x,y,z) × lanes
    std::vector<std::int32_t> element;  ///< blocks × lanes, model element index or -1
};

struct Lame {
    double lambda = 0;  ///< Pa
    double mu = 0;      ///< Pa
};

/// Filtered elements: stored K'e and what the rotation needs, one element after another.
struct FilteredElements {
    std::size_t count = 0;
    std::vector<std::int32_t> nodes;  ///< count × 4
    std::vector<double> grad;         ///< count × 9
    std::vector<double> rest;         ///< count × 12, rest corner positions x0e, m
    std::vector<double> volume;       ///< count, rest volume, m³
    /// count × 144, K'e row-major, N/m, symmetric to the bit (symmetrize_stiffness): the kernels
    /// take its rows for its columns. Empty when elastic_stiffness.
    std::vector<double> stiffness;
    /// True when the forces take each element's own elastic Ke (the implicit treatment): the
    /// kernels then compute K u from grad, the rest volume and `lame`, as the unfiltered
    /// elements do, reading 9 numbers per element instead of 144, and store no matrix
    /// (docs/runtime.md).
    bool elastic_stiffness = false;
    Lame lame;
    std::vector<double> quat;      ///< count × 4
    std::vector<double> rotation;  ///< count × 9, R row-major after the last force pass
    /// Where the rotations come from: with no groups, each element's own deformation gradient.
    /// Otherwise the filtered elements are split into groups (the connected pieces of elements
    /// sharing a node, cut to at most `group_cap` elements), and every member of a group takes
    /// the polar rotation of the mass-weighted shape match of the group's patch: the corners of
    /// every element that shares a node with a member (docs/stability.md, "Rotations from the
    /// patch"). "Shares a node" counts only the elements around the node reached from the member
    /// through shared faces, so neither stops nor patches cross a node where parts of the mesh
    /// touch only at a vertex or an edge. Group k is group_member[group_offset[k] .. group_offset[k + 1]);
    /// its patch is patch_node[patch_offset[k] .. patch_offset[k + 1]), with g = w (X − C)/ρ² per node (3
    /// each; w the normalised nodal mass, C the weighted rest centroid, ρ² = Σ w|X − C|²/3) so that
    /// A = Σ x gᵀ is the shape-match matrix, the identity at rest. The group's quaternion is kept
    /// in each member's `quat`.
    std::vector<std::uint32_t> group_offset;
    std::vector<std::int32_t> group_member;
    std::vector<std::uint32_t> patch_offset;
    std::vector<std::int32_t> patch_node;
    std::vector<double> patch_g;
    /// group_count × 9, row-major, symmetric: B⁻¹ of each group's last rotation pass, the
    /// derivative of its patch rotation, ω = B⁻¹ Σn g̃n × (Rᵀ δxn) for node displacements δx,
    /// with B = tr(S) I − sym(S), S = Rᵀ A, A the shape match at that pass's positions
    /// (docs/stability.md, "Rotations from the patch"). Zero where B is not safely positive
    /// definite (an inverted or flattened patch, where the polar factor has no derivative). The
    /// torque's reaction of the same force pass and the implicit columns of the velocity solve
    /// that follows it take it from here.
    std::vector<double> group_binv;
    std::size_t group_count() const { return group_offset.empty() ? 0 : group_offset.size() - 1; }
    /// Whether group k is one element whose patch is its own four corners
    /// (FilteredRotation::corners, or a tet that hangs by a node under patch rotations).
    bool corner_group(std::size_t k) const {
        return group_offset[k + 1] - group_offset[k] == 1 && patch_offset[k + 1] - patch_offset[k] == 4;
    }
};

/// Filtered element e's displacement in the frame R (row-major): u_c = Rᵀ(x_c − x_0) − (X_c − X_0)
/// at its corners c, x the nodal positions. It differs from Rᵀx_c − X_c by a translation, which
/// every element stiffness annihilates, so the forces and the energy are the same; but its
/// rounding is that of the element's size, not of its distance from the origin, which matters
/// where the rotation's derivative takes Σ u_c × K u_c of a small, stiff element.
inline void corner_displacements(const FilteredElements& fe, std::size_t e, const double* r, const double* x,
                                 double u[12]) noexcept {
    const std::int32_t* nd = &fe.nodes[e * 4];
    const double* rest = &fe.rest[e * 12];
    const double* p0 = x + 3 * static_cast<std::size_t>(nd[0]);
    for (int c = 0; c < 4; ++c) {
        const double* p = x + 3 * static_cast<std::size_t>(nd[c]);
        const double d[3] = {p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]};
        for (int a = 0; a < 3; ++a)
            u[c * 3 + a] = r[a] * d[0] + r[3 + a] * d[1] + r[6 + a] * d[2] - (rest[c * 3 + a] - rest[a]);
    }
}

/// The most filtered elements one rotation group holds: a larger connected piece is split so
/// that each part rotates nearly rigidly.
inline constexpr std::size_t group_cap = 32;

/// Which kernel the dispatcher picked ("avx2-fma", "baseline" or "native").
const char* kernel_name() noexcept;

/// Whether the AVX2 + FMA clones run: the CPU has them and STAB_RUNTIME_KERNEL is not
/// "baseline" (read once; FMA rounds differently, so bit-exact comparisons across machines pin
/// the baseline). False in a native build, which is compiled for its machine throughout.
bool use_avx2_kernels() noexcept;

/// Accumulate the forces of blocks [begin, end) into f (#nodes × 3) and return their elastic
/// energy. Corotational: refine the blocks' rotations by `iterations` steps first.
double block_forces(ElementBlocks& blocks, std::size_t begin, std::size_t end, const double* x, double* f,
                    Lame lame, bool corotational, int iterations) noexcept;

/// Refine the blocks' rotations by `iterations` steps without computing forces.
void block_rotations(ElementBlocks& blocks, const double* x, int iterations) noexcept;

/// Accumulate the forces of the filtered elements into f and return their elastic energy.
double filtered_forces(FilteredElements& elements, const double* x, double* f, bool corotational,
                       int iterations) noexcept;

/// Accumulate K_rot w of blocks [begin, end) into out (#nodes × 3): each element's linear
/// stiffness in the frame of the rotation its last force pass left (Re Ke Reᵀ, no refinement;
/// Ke itself when not corotational), applied to the nodal vector w. The fourth-order
/// integrator's correction (docs/accuracy.md).
void block_product(const ElementBlocks& blocks, std::size_t begin, std::size_t end, const double* w,
                   double* out, Lame lame, bool corotational) noexcept;

/// Accumulate Re K'e Reᵀ w of the filtered elements (their stored stiffness, the rotation of the
/// last force pass) into out.
void filtered_product(const FilteredElements& elements, const double* w, double* out,
                      bool corotational) noexcept;

/// Refine the filtered elements' rotations without computing forces.
void filtered_rotations(FilteredElements& elements, const double* x, int iterations) noexcept;

}  // namespace stab::runtime::detail
