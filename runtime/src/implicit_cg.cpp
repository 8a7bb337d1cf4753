// SPDX-License-Identifier: MIT
// The implicit treatment's conjugate gradient (docs/accuracy.md, "Solvers"): the product with
// M + σΔt² Σ Ue Ueᵀ, the block-Jacobi and rest-frame preconditioners' application, the stopping
// scale and the iteration; the product and the vector loops in baseline and AVX2 + FMA builds.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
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
    if (m_patch)
        return patch_product(x.data(), y.data());
#if (defined(__x86_64__) || defined(__i386__)) && !defined(STAB_NATIVE_BUILD)
    if (use_avx2_kernels())
        return removed_product_avx2(m_filtered->count, m_local.data(), m_wofs.data(), m_u.data(), x.data(),
                                    y.data());
#endif
    removed_product_baseline(m_filtered->count, m_local.data(), m_wofs.data(), m_u.data(), x.data(),
                             y.data());
}

void ImplicitRemovedStiffness::factor_block_jacobi() noexcept {
    const std::size_t nl = m_nodes.size();
    std::fill(m_prec.begin(), m_prec.end(), 0.0);
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            m_prec[9 * i + static_cast<std::size_t>(4 * a)] = m_mass[i];
    if (m_patch)
        patch_block_jacobi();
    for (std::size_t e = 0; !m_patch && e < m_filtered->count; ++e) {
        for (int a = 0; a < 4; ++a) {
            const std::int32_t la = m_local[4 * e + static_cast<std::size_t>(a)];
            if (la < 0)
                continue;
            double* pb = &m_prec[9 * static_cast<std::size_t>(la)];
            for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                const double* u = &m_u[12 * m + static_cast<std::size_t>(3 * a)];
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j)
                        pb[3 * i + j] += u[i] * u[j];
            }
        }
    }
    for (std::size_t i = 0; i < nl; ++i)
        invert3(&m_prec[9 * i]);
}

void ImplicitRemovedStiffness::precondition(bool rest_frame, const std::vector<double>& r,
                                            std::vector<double>& z) const noexcept {
    if (rest_frame)
        return precondition_rest_frame(r, z);
    cg_kernels().blocks3(m_prec.data(), r.data(), z.data(), m_nodes.size());
}

double ImplicitRemovedStiffness::cg_stop_scale(bool rest_frame) noexcept {
    // The preconditioned norm of b plus the kinetic scale v*ᵀ M v* (both J): b alone vanishes
    // when the motion is steady, and the error of δ is an error of v⁺. The rest-frame start
    // already holds P b in m_z0; otherwise m_q (free until the iteration) takes it.
    const std::vector<double>* zb = &m_z0;
    if (!rest_frame) {
        precondition(false, m_rhs, m_q);
        zb = &m_q;
    }
    double kinetic = 0;
    for (std::size_t i = 0; i < m_nodes.size(); ++i)
        for (int a = 0; a < 3; ++a)
            kinetic += m_mass[i] * m_vstar[3 * i + static_cast<std::size_t>(a)] *
                       m_vstar[3 * i + static_cast<std::size_t>(a)];
    return std::sqrt(std::max(dot(m_rhs, *zb), 0.0) + kinetic);
}

bool ImplicitRemovedStiffness::solve_cg(StepState& s, int& iterations, bool velocity) noexcept {
    const std::size_t n3 = 3 * m_nodes.size();
    const CgKernels& kernels = cg_kernels();
    const bool rest_frame = m_rest && factor_rest_frame(s.dt);
    // Block-Jacobi preconditioner: the inverse of each node's 3×3 diagonal block (also where
    // the rest-frame factorisation failed).
    if (!rest_frame)
        factor_block_jacobi();

    // Warm start: v⁺ ≈ v* plus the last step's correction v⁺ − v* (zero after a state change),
    // as the increment δ = v⁺ − v₋.
    std::vector<double>& kept = velocity ? m_correction : m_acc_correction;
    bool& have_kept = velocity ? m_have_correction : m_have_acc_correction;
    // With the rest-frame preconditioner the start is its solution P b instead: exact where a
    // piece shares one rotation, and never the warm start's v* − v₋, whose product with a stiff
    // removed mode (10¹¹ × its mass for a 10⁻¹² sliver) cancels all the digits of the residual.
    if (rest_frame) {
        precondition(true, m_rhs, m_sol);
        m_z0 = m_sol;  // P b, for the stopping scale below
    } else
        for (std::size_t q = 0; q < n3; ++q)
            m_sol[q] = m_vstar[q] - m_vminus[q] + (have_kept ? kept[q] : 0.0);
    const double stop = m_settings.cg_tolerance * cg_stop_scale(rest_frame);
    apply_system(m_sol, m_q);
    for (std::size_t i = 0; i < n3; ++i)
        m_r[i] = m_rhs[i] - m_q[i];
    precondition(rest_frame, m_r, m_z);
    m_p = m_z;
    double rz = dot(m_r, m_z);
    // Stop on the preconditioned residual relative to the scale above.
    iterations = 0;
    while (std::sqrt(std::max(rz, 0.0)) > stop) {
        if (iterations >= m_settings.cg_max_iterations)
            return false;
        apply_system(m_p, m_q);
        const double pq = dot(m_p, m_q);
        if (!(pq > 0))
            return false;
        const double alpha = rz / pq;
        kernels.step(alpha, m_p.data(), m_q.data(), m_sol.data(), m_r.data(), n3);
        precondition(rest_frame, m_r, m_z);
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
        precondition(rest_frame, m_r, m_z);
        if (!(std::sqrt(std::max(dot(m_r, m_z), 0.0)) <= 10 * stop))
            return false;
    }
    for (std::size_t i = 0; i < n3; ++i)
        kept[i] = m_vminus[i] + m_sol[i] - m_vstar[i];
    have_kept = true;
    // The rest-frame start is itself a solve (a triangular pair): it counts as one iteration, so
    // a step whose start was already exact reports 1, as a direct solve does.
    if (rest_frame)
        ++iterations;
    return true;
}

}  // namespace stab::runtime::detail
