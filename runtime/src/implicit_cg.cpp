// SPDX-License-Identifier: MIT
// The implicit treatment's conjugate gradient (docs/accuracy.md, "Solvers"): the product with
// M + σΔt² Σ Ue Ueᵀ, the block-Jacobi and rest-frame preconditioners' application, the stopping
// scale and the iteration; the product and the vector loops in baseline and AVX2 + FMA builds.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "forces.hpp"
#include "implicit.hpp"

namespace stab::runtime::detail {

namespace {

// The CG's vector loops, compiled twice like removed_product: the dot product (four running sums),
// the step x += αp, r −= αq, the direction p = z + βp, and the 3 × 3 block-Jacobi product.
#define STAB_CG_INLINE inline __attribute__((always_inline))
STAB_CG_INLINE double dot_impl(const double* a, const double* b, std::size_t n) {
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    std::size_t i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; ++i)
        s0 += a[i] * b[i];
    return (s0 + s1) + (s2 + s3);
}
STAB_CG_INLINE void step_impl(double alpha, const double* p, const double* q, double* x, double* r,
                              std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
        x[i] += alpha * p[i];
        r[i] -= alpha * q[i];
    }
}
STAB_CG_INLINE void direction_impl(double beta, const double* z, double* p, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i)
        p[i] = z[i] + beta * p[i];
}
STAB_CG_INLINE void blocks3_impl(const double* m, const double* r, double* z, std::size_t nodes) {
    for (std::size_t i = 0; i < nodes; ++i) {
        const double* mi = m + 9 * i;
        const double* ri = r + 3 * i;
        double* zi = z + 3 * i;
        for (int a = 0; a < 3; ++a)
            zi[a] = mi[3 * a] * ri[0] + mi[3 * a + 1] * ri[1] + mi[3 * a + 2] * ri[2];
    }
}

struct CgKernels {
    double (*dot)(const double*, const double*, std::size_t);
    void (*step)(double, const double*, const double*, double*, double*, std::size_t);
    void (*direction)(double, const double*, double*, std::size_t);
    void (*blocks3)(const double*, const double*, double*, std::size_t);
};

// clang-format off
#define STAB_CG_KERNELS(attr, suffix)                                                                       \
    attr double dot_##suffix(const double* a, const double* b, std::size_t n) { return dot_impl(a, b, n); } \
    attr void step_##suffix(double al, const double* p, const double* q, double* x, double* r,              \
                            std::size_t n) { step_impl(al, p, q, x, r, n); }                                \
    attr void direction_##suffix(double be, const double* z, double* p, std::size_t n) {                    \
        direction_impl(be, z, p, n); }                                                                      \
    attr void blocks3_##suffix(const double* m, const double* r, double* z, std::size_t n) {                \
        blocks3_impl(m, r, z, n); }                                                                         \
    constexpr CgKernels cg_##suffix = {dot_##suffix, step_##suffix, direction_##suffix, blocks3_##suffix};
// clang-format on

STAB_CG_KERNELS(, baseline)
#if (defined(__x86_64__) || defined(__i386__)) && !defined(STAB_NATIVE_BUILD)
STAB_CG_KERNELS(__attribute__((target("avx2,fma"))), avx2)
#endif

const CgKernels& cg_kernels() noexcept {
#if (defined(__x86_64__) || defined(__i386__)) && !defined(STAB_NATIVE_BUILD)
    if (use_avx2_kernels())
        return cg_avx2;
#endif
    return cg_baseline;
}

double dot(const std::vector<double>& a, const std::vector<double>& b) noexcept {
    return cg_kernels().dot(a.data(), b.data(), a.size());
}

// The inverse of a 3×3 matrix (row-major), in place.
void invert3(double* m) noexcept {
    const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
                       m[2] * (m[3] * m[7] - m[4] * m[6]);
    const double inv[9] = {(m[4] * m[8] - m[5] * m[7]) / det, (m[2] * m[7] - m[1] * m[8]) / det,
                           (m[1] * m[5] - m[2] * m[4]) / det, (m[5] * m[6] - m[3] * m[8]) / det,
                           (m[0] * m[8] - m[2] * m[6]) / det, (m[2] * m[3] - m[0] * m[5]) / det,
                           (m[3] * m[7] - m[4] * m[6]) / det, (m[1] * m[6] - m[0] * m[7]) / det,
                           (m[0] * m[4] - m[1] * m[3]) / det};
    std::copy(inv, inv + 9, m);
}

}  // namespace

namespace {

// y (3 × local) += Σe Ue (Ueᵀ xe), column by column, scattered straight into y: the CG's inner
// loop and the largest part of the solve (docs/accuracy.md, the 10⁵-tet liver). Compiled twice,
// for the baseline and for AVX2 + FMA; `use_avx2_kernels` (forces.hpp) picks, as for the forces.
inline __attribute__((always_inline)) void removed_product(std::size_t count, const std::int32_t* local,
                                                           const std::uint32_t* wofs, const double* u_all,
                                                           const double* x, double* y) {
    for (std::size_t e = 0; e < count; ++e) {
        const std::int32_t* loc = &local[4 * e];
        double xe[12];
        for (int b = 0; b < 4; ++b) {
            const double* xb = loc[b] >= 0 ? &x[3 * static_cast<std::size_t>(loc[b])] : nullptr;
            for (int j = 0; j < 3; ++j)
                xe[3 * b + j] = xb ? xb[j] : 0.0;
        }
        for (std::uint32_t m = wofs[e]; m < wofs[e + 1]; ++m) {
            const double* u = &u_all[12 * m];
            double t = 0;
            for (int q = 0; q < 12; ++q)
                t += u[q] * xe[q];
            for (int a = 0; a < 4; ++a) {
                if (loc[a] < 0)
                    continue;
                double* ya = &y[3 * static_cast<std::size_t>(loc[a])];
                for (int i = 0; i < 3; ++i)
                    ya[i] += t * u[3 * a + i];
            }
        }
    }
}

void removed_product_baseline(std::size_t count, const std::int32_t* local, const std::uint32_t* wofs,
                              const double* u, const double* x, double* y) {
    removed_product(count, local, wofs, u, x, y);
}

#if (defined(__x86_64__) || defined(__i386__)) && !defined(STAB_NATIVE_BUILD)
__attribute__((target("avx2,fma"))) void removed_product_avx2(std::size_t count, const std::int32_t* local,
                                                              const std::uint32_t* wofs, const double* u,
                                                              const double* x, double* y) {
    removed_product(count, local, wofs, u, x, y);
}
#endif

}  // namespace

void ImplicitRemovedStiffness::apply_system(const std::vector<double>& x,
                                            std::vector<double>& y) const noexcept {
    const std::size_t nl = m_nodes.size();
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            y[3 * i + static_cast<std::size_t>(a)] = m_mass[i] * x[3 * i + static_cast<std::size_t>(a)];
    if (m_patch && !m_folded)
        return patch_product(x.data(), y.data());
    const double* u = m_folded ? m_uf.data() : m_u.data();
#if (defined(__x86_64__) || defined(__i386__)) && !defined(STAB_NATIVE_BUILD)
    if (use_avx2_kernels())
        return removed_product_avx2(m_filtered->count, m_local.data(), m_wofs.data(), u, x.data(), y.data());
#endif
    removed_product_baseline(m_filtered->count, m_local.data(), m_wofs.data(), u, x.data(), y.data());
}

void ImplicitRemovedStiffness::factor_block_jacobi() noexcept {
    const std::size_t nl = m_nodes.size();
    std::fill(m_prec.begin(), m_prec.end(), 0.0);
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            m_prec[9 * i + static_cast<std::size_t>(4 * a)] = m_mass[i];
    if (m_patch && !m_folded) {
        patch_block_jacobi();
    } else {
        const std::vector<double>& columns = m_folded ? m_uf : m_u;
        for (std::size_t e = 0; e < m_filtered->count; ++e)
            for (int a = 0; a < 4; ++a) {
                const std::int32_t la = m_local[4 * e + static_cast<std::size_t>(a)];
                if (la < 0)
                    continue;
                double* pb = &m_prec[9 * static_cast<std::size_t>(la)];
                for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                    const double* u = &columns[12 * m + static_cast<std::size_t>(3 * a)];
                    for (int i = 0; i < 3; ++i)
                        for (int j = 0; j < 3; ++j)
                            pb[3 * i + j] += u[i] * u[j];
                }
            }
    }
    // The light nodes' blocks' Frobenius norms before and after the inversion, for the CG's
    // rounding floor (cg_stop_scale).
    auto norm9 = [](const double* b) {
        double sum = 0;
        for (int k = 0; k < 9; ++k)
            sum += b[k] * b[k];
        return std::sqrt(sum);
    };
    m_block_norm.resize(2 * m_light.size());
    for (std::size_t j = 0; j < m_light.size(); ++j)
        m_block_norm[2 * j] = norm9(&m_prec[9 * m_light[j]]);
    for (std::size_t i = 0; i < nl; ++i)
        invert3(&m_prec[9 * i]);
    for (std::size_t j = 0; j < m_light.size(); ++j)
        m_block_norm[2 * j + 1] = norm9(&m_prec[9 * m_light[j]]);
}

void ImplicitRemovedStiffness::find_light_nodes() noexcept {
    // Nodes under a millionth of the mean mass of the system (cg_stop_scale says why); the masses
    // are fixed when the treatment is made, and so is this.
    constexpr double light = 1e-6;
    const std::size_t nl = m_nodes.size();
    m_total_mass = 0;
    for (std::size_t i = 0; i < nl; ++i)
        m_total_mass += m_mass[i];
    m_light.clear();
    for (std::size_t i = 0; i < nl; ++i)
        if (m_mass[i] < light * m_total_mass / static_cast<double>(nl))
            m_light.push_back(static_cast<std::uint32_t>(i));
}

void ImplicitRemovedStiffness::precondition(bool factored, const std::vector<double>& r,
                                            std::vector<double>& z) const noexcept {
    if (factored)
        return m_cap ? precondition_capacitance(r, z) : precondition_rest_frame(r, z);
    cg_kernels().blocks3(m_prec.data(), r.data(), z.data(), m_nodes.size());
}

double ImplicitRemovedStiffness::cg_stop_scale(bool factored, bool velocity) noexcept {
    // The stop is relative to b plus the velocity at hand (b alone vanishes when the motion is
    // steady, and the error of δ is an error of v⁺), in energy: the preconditioned norm of b
    // plus the kinetic energy. The total alone lets a node whose mass is a negligible share of
    // it keep an error as large as its own motion: a node under a millionth of the mean mass (a
    // tet that hangs by a node on a body 10¹² times heavier, or any part of the system that
    // light) also gets a stop of its own, b_iᵀ(P b)_i + m_i |v_i|² plus its mass share of the
    // total, which a stiff removed mode, whose flywheel turns a velocity error into (ωeΔt)² times
    // its energy, needs. The velocity is the velocity solve's last corrected v₋ (every scheme but
    // backward, whose b = M v* does not vanish), not v*: v* holds the explicit kick of the full
    // stiffness, which on a stiff removed mode is about (ωeΔt)² times that mode's energy (10⁴
    // for a 10⁻⁴ tet on a unit cube's step). The rest-frame start already holds P b in m_z0;
    // otherwise m_q (free until the iteration) takes it; `factored`: the rest-frame or the
    // capacitance start. Returns the total's stop (J^½); m_node_stop holds each light node's,
    // squared (J).
    const std::vector<double>* zb = &m_z0;
    if (!factored) {
        precondition(false, m_rhs, m_q);
        zb = &m_q;
    }
    const std::vector<double>& v = velocity && m_theta > 0 ? m_vfree_old : m_vstar;
    const std::size_t nl = m_nodes.size();
    auto own = [&](std::size_t i) {
        double sum = 0;
        for (std::size_t a = 0; a < 3; ++a) {
            const std::size_t q = 3 * i + a;
            sum += m_rhs[q] * (*zb)[q] + m_mass[i] * v[q] * v[q];
        }
        return sum;
    };
    double total = 0;
    for (std::size_t i = 0; i < nl; ++i)
        total += own(i);
    total = std::max(total, 0.0);
    const double tol2 = m_settings.cg_tolerance * m_settings.cg_tolerance;
    // A node's residual cannot go below the rounding of its row of the product, about ε times
    // its diagonal block times the unknown (a stiff removed mode's block is up to 10¹¹ times
    // the mass): its stop is at least that floor, seen through its preconditioner block.
    m_node_stop.resize(m_light.size());
    if (!m_light.empty()) {
        double unknown = 0;
        for (std::size_t q = 0; q < 3 * nl; ++q)
            unknown = std::max(unknown, std::abs((*zb)[q]));
        constexpr double rounding = 64 * std::numeric_limits<double>::epsilon();
        for (std::size_t j = 0; j < m_light.size(); ++j) {
            const std::size_t i = m_light[j];
            const double floor_i = rounding * m_block_norm[2 * j] * unknown;
            m_node_stop[j] = std::max(tol2 * (std::max(own(i), 0.0) + total * m_mass[i] / m_total_mass),
                                      floor_i * floor_i * m_block_norm[2 * j + 1]);
        }
    }
    return std::sqrt(tol2 * total);
}

bool ImplicitRemovedStiffness::nodes_met(double factor) const noexcept {
    for (std::size_t j = 0; j < m_light.size(); ++j) {
        const std::size_t q = 3 * static_cast<std::size_t>(m_light[j]);
        const double own = m_r[q] * m_z[q] + m_r[q + 1] * m_z[q + 1] + m_r[q + 2] * m_z[q + 2];
        if (!(own <= factor * m_node_stop[j]))
            return false;
    }
    return true;
}

bool ImplicitRemovedStiffness::solve_cg(StepState& s, int& iterations, bool velocity) noexcept {
    if (!m_cap)
        return solve_cg_once(s, iterations, velocity);
    // The capacitance factor is refreshed only when a solve needs it: one that took more CG
    // iterations than m_cap_refactor_after, or failed on an older factor (then retried on
    // a fresh one), or a state change or a new Δt (factor_capacitance).
    const bool fresh = capacitance_fresh(s.dt);
    bool ok = solve_cg_once(s, iterations, velocity);
    if (!ok && !fresh) {
        capacitance_stale();
        int again = 0;
        ok = solve_cg_once(s, again, velocity);
        iterations += again;
        return ok;
    }
    if (ok && iterations > m_cap_refactor_after + 1)  // the start counts as one
        capacitance_stale();
    return ok;
}

bool ImplicitRemovedStiffness::solve_cg_once(StepState& s, int& iterations, bool velocity) noexcept {
    const std::size_t n3 = 3 * m_nodes.size();
    const CgKernels& kernels = cg_kernels();
    // A factored preconditioner: the rest-frame one or the capacitance one (where either fails,
    // the blocks; a system with light nodes has no capacitance factor, setup_capacitance).
    const bool factored = (m_rest && factor_rest_frame(s.dt)) || (m_cap && factor_capacitance(s.dt));
    // Block-Jacobi preconditioner: the inverse of each node's 3×3 diagonal block (also where
    // the rest-frame factorisation failed; with it, where there are light nodes, for their
    // blocks' norms in the stop's rounding floor).
    if (!factored || !m_light.empty())
        factor_block_jacobi();

    // Warm start: v⁺ ≈ v* plus the last step's correction v⁺ − v* (zero after a state change),
    // as the increment δ = v⁺ − v₋.
    std::vector<double>& kept = velocity ? m_correction : m_acc_correction;
    bool& have_kept = velocity ? m_have_correction : m_have_acc_correction;
    // With a factored preconditioner the start is its solution P b instead: exact where a
    // piece shares one rotation (rest frame) or on a fresh factor (capacitance), and never the
    // warm start's v* − v₋, whose product with a stiff removed mode (10¹¹ × its mass for a 10⁻¹²
    // sliver) cancels all the digits of the residual.
    if (factored) {
        precondition(true, m_rhs, m_sol);
        m_z0 = m_sol;  // P b, for the stopping scale below
    } else
        for (std::size_t q = 0; q < n3; ++q)
            m_sol[q] = m_vstar[q] - m_vminus[q] + (have_kept ? kept[q] : 0.0);
    const double stop = cg_stop_scale(factored, velocity);
    apply_system(m_sol, m_q);
    for (std::size_t i = 0; i < n3; ++i)
        m_r[i] = m_rhs[i] - m_q[i];
    precondition(factored, m_r, m_z);
    m_p = m_z;
    double rz = dot(m_r, m_z);
    // Stop on the preconditioned residual relative to the scales above, in total and at every
    // node (a NaN meets neither).
    auto met = [&](double rz_now, double factor) {
        return std::sqrt(std::max(rz_now, 0.0)) <= factor * stop && nodes_met(factor * factor);
    };
    iterations = 0;
    while (!met(rz, 1)) {
        if (iterations >= m_settings.cg_max_iterations)
            return false;
        apply_system(m_p, m_q);
        const double pq = dot(m_p, m_q);
        if (!(pq > 0))
            return false;
        const double alpha = rz / pq;
        kernels.step(alpha, m_p.data(), m_q.data(), m_sol.data(), m_r.data(), n3);
        precondition(factored, m_r, m_z);
        const double rz_new = dot(m_r, m_z);
        const double beta = rz_new / rz;
        rz = rz_new;
        kernels.direction(beta, m_z.data(), m_p.data(), n3);
        ++iterations;
    }
    // The recurrence's residual drifts from the true one when the system is very ill-conditioned
    // (it then reports convergence for garbage): check the true residual, within 10× the stop
    // (after no iteration, the residual at hand is the true one).
    if (iterations > 0) {
        apply_system(m_sol, m_q);
        for (std::size_t i = 0; i < n3; ++i)
            m_r[i] = m_rhs[i] - m_q[i];
        precondition(factored, m_r, m_z);
        if (!met(dot(m_r, m_z), 10))
            return false;
    }
    for (std::size_t i = 0; i < n3; ++i)
        kept[i] = m_vminus[i] + m_sol[i] - m_vstar[i];
    have_kept = true;
    // A factored start is itself a solve (a triangular pair): it counts as one iteration, so
    // a step whose start was already exact reports 1, as a direct solve does.
    if (factored)
        ++iterations;
    return true;
}

}  // namespace stab::runtime::detail
