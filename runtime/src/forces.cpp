// SPDX-License-Identifier: MIT
#include "forces.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string_view>
#include <type_traits>

namespace stab::runtime::detail {
namespace {

typedef double vd __attribute__((vector_size(lanes * sizeof(double))));

#define STAB_INLINE inline __attribute__((always_inline))

STAB_INLINE vd load(const double* p) {
    vd v;
    std::memcpy(&v, p, sizeof v);
    return v;
}
STAB_INLINE void store(double* p, vd v) { std::memcpy(p, &v, sizeof v); }
STAB_INLINE double load1(const double* p) { return *p; }

// Masks and blends written with bit operations, so that they stay vector instructions.
typedef long vm __attribute__((vector_size(lanes * sizeof(double))));
STAB_INLINE vm gt(vd a, vd b) { return a > b; }
STAB_INLINE bool gt(double a, double b) { return a > b; }
STAB_INLINE vm both(vm a, vm b) { return a & b; }
STAB_INLINE bool both(bool a, bool b) { return a && b; }
STAB_INLINE vd sel(vm m, vd a, vd b) { return (vd)((m & (vm)a) | (~m & (vm)b)); }
STAB_INLINE double sel(bool m, double a, double b) { return m ? a : b; }
STAB_INLINE vd vabs(vd a) {
    const vm mask = vm{} + 0x7fffffffffffffffL;
    return (vd)((vm)a & mask);
}
STAB_INLINE double vabs(double a) { return a < 0 ? -a : a; }
STAB_INLINE vd vmax(vd a, vd b) { return sel(gt(a, b), a, b); }
STAB_INLINE double vmax(double a, double b) { return a > b ? a : b; }

// Rotation matrix (row-major) of a unit quaternion.
template <class T>
STAB_INLINE void quat_to_matrix(const T q[4], T r[9]) {
    const T w = q[0], x = q[1], y = q[2], z = q[3];
    const T xx = 2.0 * x * x, yy = 2.0 * y * y, zz = 2.0 * z * z;
    const T xy = 2.0 * x * y, xz = 2.0 * x * z, yz = 2.0 * y * z;
    const T wx = 2.0 * w * x, wy = 2.0 * w * y, wz = 2.0 * w * z;
    r[0] = 1.0 - (yy + zz);
    r[1] = xy - wz;
    r[2] = xz + wy;
    r[3] = xy + wz;
    r[4] = 1.0 - (xx + zz);
    r[5] = yz - wx;
    r[6] = xz - wy;
    r[7] = yz + wx;
    r[8] = 1.0 - (xx + yy);
}

// S = Rᵀ F (row-major 3 × 3).
template <class T>
STAB_INLINE void rt_times(const T r[9], const T f[9], T s[9]) {
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
            s[a * 3 + b] = r[a] * f[b] + r[3 + a] * f[3 + b] + r[6 + a] * f[6 + b];
}

// H = tr(S) I − sym(S), the derivative of the polar condition skew(S) = 0 (S = RᵀF) in the
// rotation: its adjugate (cofactors c), determinant, and whether it is safely positive definite.
template <class T>
struct PolarHessian {
    T c00, c01, c02, c11, c12, c22, det;
    decltype(gt(T{}, T{})) positive;
};
template <class T>
STAB_INLINE PolarHessian<T> polar_hessian(const T s[9]) {
    const T h00 = s[4] + s[8], h11 = s[0] + s[8], h22 = s[0] + s[4];
    const T h01 = -0.5 * (s[1] + s[3]), h02 = -0.5 * (s[2] + s[6]), h12 = -0.5 * (s[5] + s[7]);
    PolarHessian<T> h;
    h.c00 = h11 * h22 - h12 * h12, h.c01 = h02 * h12 - h01 * h22, h.c02 = h01 * h12 - h02 * h11;
    h.c11 = h00 * h22 - h02 * h02, h.c12 = h01 * h02 - h00 * h12, h.c22 = h00 * h11 - h01 * h01;
    h.det = h00 * h.c00 + h01 * h.c01 + h02 * h.c02;
    const T th = (h00 + h11 + h22) * (1.0 / 3.0);
    const T zero{};
    h.positive =
        both(both(gt(th, zero), gt(h00, zero)), both(gt(h.c22, zero), gt(h.det, 1e-6 * th * th * th)));
    return h;
}

// One refinement of the unit quaternion q towards the rotation of the polar decomposition of F.
// Where given, *step gets the Newton step's size |ω|₁ in radians (infinite where the fallback
// step was taken): the error left after it is of order its square.
template <class T>
STAB_INLINE void refine(const T f[9], T q[4], T* step = nullptr) {
    T r[9], s[9];
    quat_to_matrix(q, r);
    rt_times(r, f, s);
    // skew(S) = 0 is the polar condition; b = vee(S − Sᵀ).
    const T b0 = s[7] - s[5], b1 = s[2] - s[6], b2 = s[3] - s[1];
    const T tr = s[0] + s[4] + s[8];
    // Newton step ω = H⁻¹ b by the adjugate: ω = w / den.
    const PolarHessian<T> h = polar_hessian(s);
    const T &c00 = h.c00, &c01 = h.c01, &c02 = h.c02, &c11 = h.c11, &c12 = h.c12, &c22 = h.c22, &det = h.det;
    const auto newton_ok = h.positive;
    // Where H is not safely positive definite (inverted, degenerate F): the step of
    // Müller et al. 2016, ω = b / (|tr S| + ε).
    const T w0 = sel(newton_ok, c00 * b0 + c01 * b1 + c02 * b2, b0);
    const T w1 = sel(newton_ok, c01 * b0 + c11 * b1 + c12 * b2, b1);
    const T w2 = sel(newton_ok, c02 * b0 + c12 * b1 + c22 * b2, b2);
    const T den = sel(newton_ok, det, vabs(tr) + 1e-9);
    if (step)
        *step = sel(newton_ok, (vabs(w0) + vabs(w1) + vabs(w2)) / den,
                    T{} + std::numeric_limits<double>::infinity());
    // Cayley quaternion of u = ω / (4 max(1, |ω|₁)): p = ((1 − |u|²), 2u) / (1 + |u|²), exactly
    // unit, a rotation by about |ω| capped near one radian; with ω = w/den and M = max(den, |w|₁)
    // this needs a single division.
    const T big = vmax(den, vabs(w0) + vabs(w1) + vabs(w2));
    const T m2 = 16.0 * big * big, ww = w0 * w0 + w1 * w1 + w2 * w2;
    const T inv = 1.0 / (m2 + ww);
    const T pw = (m2 - ww) * inv, k = 8.0 * big * inv;
    const T p0 = k * w0, p1 = k * w1, p2 = k * w2;
    // q ← q ⊗ p (the correction acts in the element's frame: R ← R R(p)).
    const T qw = q[0], qx = q[1], qy = q[2], qz = q[3];
    q[0] = qw * pw - (qx * p0 + qy * p1 + qz * p2);
    q[1] = qw * p0 + qx * pw + (qy * p2 - qz * p1);
    q[2] = qw * p1 + qy * pw + (qz * p0 - qx * p2);
    q[3] = qw * p2 + qz * pw + (qx * p1 - qy * p0);
}

// Pull |q| back to 1 (one Newton step of 1/√n around n = 1; rounding drift is tiny).
template <class T>
STAB_INLINE void renormalize(T q[4]) {
    const T n = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    const T k = 0.5 * (3.0 - n);
    for (int i = 0; i < 4; ++i)
        q[i] *= k;
}

// Deformation gradient F = Σ_{i=1..3} (x_i − x_0) ∇N_iᵀ (row-major).
template <class T>
STAB_INLINE void deformation_gradient(const T x[4][3], const T g[9], T f[9]) {
    for (int a = 0; a < 3; ++a) {
        const T d1 = x[1][a] - x[0][a], d2 = x[2][a] - x[0][a], d3 = x[3][a] - x[0][a];
        for (int b = 0; b < 3; ++b)
            f[a * 3 + b] = d1 * g[b] + d2 * g[3 + b] + d3 * g[6 + b];
    }
}

// Corner positions of a block, lane by lane (a scalar gather, then vector loads).
STAB_INLINE void gather(const std::int32_t* nd, const double* x, vd xc[4][3]) {
    alignas(64) double buf[4][3][lanes];
    for (int c = 0; c < 4; ++c)
        for (int l = 0; l < lanes; ++l) {
            const double* p = x + 3 * static_cast<std::size_t>(nd[c * lanes + l]);
            buf[c][0][l] = p[0];
            buf[c][1][l] = p[1];
            buf[c][2][l] = p[2];
        }
    for (int c = 0; c < 4; ++c)
        for (int a = 0; a < 3; ++a)
            xc[c][a] = load(buf[c][a]);
}

// Linear stress σ = λ tr(ε) I + 2μ ε of the small strain ε = sym(S) − offset·I (offset 1 for the
// strain of a deformation gradient in the element frame, 0 for that of a displacement gradient),
// and 2 × its energy density, σ : ε.
template <class T>
STAB_INLINE void small_strain_stress(const T s[9], double offset, Lame lame, T sg[9],
                                     T& twice_energy_density) {
    const T e00 = s[0] - offset, e11 = s[4] - offset, e22 = s[8] - offset;
    const T e01 = 0.5 * (s[1] + s[3]), e02 = 0.5 * (s[2] + s[6]), e12 = 0.5 * (s[5] + s[7]);
    const T tr = e00 + e11 + e22;
    const T lt = lame.lambda * tr;
    const double m2 = 2.0 * lame.mu;
    sg[0] = lt + m2 * e00;
    sg[1] = m2 * e01;
    sg[2] = m2 * e02;
    sg[3] = m2 * e01;
    sg[4] = lt + m2 * e11;
    sg[5] = m2 * e12;
    sg[6] = m2 * e02;
    sg[7] = m2 * e12;
    sg[8] = lt + m2 * e22;
    twice_energy_density =
        lt * tr + m2 * (e00 * e00 + e11 * e11 + e22 * e22 + 2.0 * (e01 * e01 + e02 * e02 + e12 * e12));
}

// Corner vectors sign · P ∇N_i with P = V R σ (V σ when not corotational), corner 0 the negated
// sum, added into out at the block's corners, lane by lane.
template <bool Corotational>
STAB_INLINE void scatter_corners(const vd r[9], const vd sg[9], vd vol, const vd g[9], double sign,
                                 const std::int32_t* nd, double* out) {
    vd pm[9];
    if constexpr (Corotational) {
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                pm[a * 3 + b] =
                    vol * (r[a * 3] * sg[b] + r[a * 3 + 1] * sg[3 + b] + r[a * 3 + 2] * sg[6 + b]);
    } else {
        for (int i = 0; i < 9; ++i)
            pm[i] = vol * sg[i];
    }
    vd fc[4][3];
    for (int a = 0; a < 3; ++a) {
        fc[0][a] = vd{};
        for (int i = 1; i < 4; ++i) {
            const int gi = (i - 1) * 3;
            fc[i][a] = sign * (pm[a * 3] * g[gi] + pm[a * 3 + 1] * g[gi + 1] + pm[a * 3 + 2] * g[gi + 2]);
            fc[0][a] -= fc[i][a];
        }
    }
    for (int l = 0; l < lanes; ++l)
        for (int c = 0; c < 4; ++c) {
            double* p = out + 3 * static_cast<std::size_t>(nd[c * lanes + l]);
            p[0] += fc[c][0][l];
            p[1] += fc[c][1][l];
            p[2] += fc[c][2][l];
        }
}

template <bool Corotational>
STAB_INLINE double blocks_impl(ElementBlocks& eb, std::size_t begin, std::size_t end, const double* x,
                               double* fout, Lame lame, int iterations) {
    vd energy = {};
    for (std::size_t blk = begin; blk < end; ++blk) {
        const std::int32_t* nd = &eb.nodes[blk * 4 * lanes];
        vd xc[4][3];
        gather(nd, x, xc);
        vd g[9];
        for (int k = 0; k < 9; ++k)
            g[k] = load(&eb.grad[(blk * 9 + k) * lanes]);
        const vd vol = load(&eb.volume[blk * lanes]);
        vd f[9];
        deformation_gradient(xc, g, f);
        vd r[9], s[9];
        if constexpr (Corotational) {
            vd q[4];
            double* qp = &eb.quat[blk * 4 * lanes];
            for (int i = 0; i < 4; ++i)
                q[i] = load(qp + i * lanes);
            for (int it = 0; it < iterations; ++it)
                refine(f, q);
            renormalize(q);
            for (int i = 0; i < 4; ++i)
                store(qp + i * lanes, q[i]);
            quat_to_matrix(q, r);
            rt_times(r, f, s);
        } else {
            for (int i = 0; i < 9; ++i)
                s[i] = f[i];
        }
        // Small strain in the element frame and its stress; f_i = −P ∇N_i, f_0 = −(f_1 + f_2 + f_3).
        vd sg[9], twice_density;
        small_strain_stress(s, 1.0, lame, sg, twice_density);
        energy += 0.5 * vol * twice_density;
        scatter_corners<Corotational>(r, sg, vol, g, -1.0, nd, fout);
    }
    double sum = 0;
    for (int l = 0; l < lanes; ++l)
        sum += energy[l];
    return sum;
}

// K_rot w per block: with G = Σ (w_i − w_0) ∇N_iᵀ, the linear stress of sym(Rᵀ G) rotated back,
// (K w)_i = V R σ ∇N_i: the force kernel's arithmetic with w for x, no −I and the opposite sign.
template <bool Corotational>
STAB_INLINE void product_impl(const ElementBlocks& eb, std::size_t begin, std::size_t end, const double* w,
                              double* out, Lame lame) {
    for (std::size_t blk = begin; blk < end; ++blk) {
        const std::int32_t* nd = &eb.nodes[blk * 4 * lanes];
        vd wc[4][3];
        gather(nd, w, wc);
        vd g[9];
        for (int k = 0; k < 9; ++k)
            g[k] = load(&eb.grad[(blk * 9 + k) * lanes]);
        const vd vol = load(&eb.volume[blk * lanes]);
        vd gw[9], r[9], s[9];
        deformation_gradient(wc, g, gw);
        if constexpr (Corotational) {
            vd q[4];
            const double* qp = &eb.quat[blk * 4 * lanes];
            for (int i = 0; i < 4; ++i)
                q[i] = load(qp + i * lanes);
            quat_to_matrix(q, r);
            rt_times(r, gw, s);
        } else {
            for (int i = 0; i < 9; ++i)
                s[i] = gw[i];
        }
        vd sg[9], unused;
        small_strain_stress(s, 0.0, lame, sg, unused);
        scatter_corners<Corotational>(r, sg, vol, g, 1.0, nd, out);
    }
}

STAB_INLINE void rotations_impl(ElementBlocks& eb, const double* x, int iterations) {
    for (std::size_t blk = 0; blk < eb.block_count; ++blk) {
        const std::int32_t* nd = &eb.nodes[blk * 4 * lanes];
        vd xc[4][3];
        gather(nd, x, xc);
        vd g[9], f[9], q[4];
        for (int k = 0; k < 9; ++k)
            g[k] = load(&eb.grad[(blk * 9 + k) * lanes]);
        deformation_gradient(xc, g, f);
        double* qp = &eb.quat[blk * 4 * lanes];
        for (int i = 0; i < 4; ++i)
            q[i] = load(qp + i * lanes);
        for (int it = 0; it < iterations; ++it) {
            refine(f, q);
            renormalize(q);
        }
        for (int i = 0; i < 4; ++i)
            store(qp + i * lanes, q[i]);
    }
}

double blocks_baseline(ElementBlocks& eb, std::size_t b, std::size_t e, const double* x, double* f, Lame l,
                       bool corot, int it) {
    return corot ? blocks_impl<true>(eb, b, e, x, f, l, it) : blocks_impl<false>(eb, b, e, x, f, l, it);
}
void rotations_baseline(ElementBlocks& eb, const double* x, int it) { rotations_impl(eb, x, it); }
void product_baseline(const ElementBlocks& eb, std::size_t b, std::size_t e, const double* w, double* out,
                      Lame l, bool corot) {
    corot ? product_impl<true>(eb, b, e, w, out, l) : product_impl<false>(eb, b, e, w, out, l);
}

#if (defined(__x86_64__) || defined(__i386__)) && !defined(STAB_NATIVE_BUILD)
#define STAB_HAVE_AVX2_CLONE 1
__attribute__((target("avx2,fma"))) double blocks_avx2(ElementBlocks& eb, std::size_t b, std::size_t e,
                                                       const double* x, double* f, Lame l, bool corot,
                                                       int it) {
    return corot ? blocks_impl<true>(eb, b, e, x, f, l, it) : blocks_impl<false>(eb, b, e, x, f, l, it);
}
__attribute__((target("avx2,fma"))) void rotations_avx2(ElementBlocks& eb, const double* x, int it) {
    rotations_impl(eb, x, it);
}
__attribute__((target("avx2,fma"))) void product_avx2(const ElementBlocks& eb, std::size_t b, std::size_t e,
                                                      const double* w, double* out, Lame l, bool corot) {
    corot ? product_impl<true>(eb, b, e, w, out, l) : product_impl<false>(eb, b, e, w, out, l);
}
bool use_avx2() noexcept { return use_avx2_kernels(); }
#endif

}  // namespace

#if defined(STAB_HAVE_AVX2_CLONE)
bool use_avx2_kernels() noexcept {
    static const bool yes = [] {
        const char* forced = std::getenv("STAB_RUNTIME_KERNEL");
        if (forced && std::string_view(forced) == "baseline")
            return false;
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    }();
    return yes;
}
#else
bool use_avx2_kernels() noexcept { return false; }
#endif

const char* kernel_name() noexcept {
#if defined(STAB_NATIVE_BUILD)
    return "native";
#elif defined(STAB_HAVE_AVX2_CLONE)
    return use_avx2() ? "avx2-fma" : "baseline";
#else
    return "baseline";
#endif
}

double block_forces(ElementBlocks& blocks, std::size_t begin, std::size_t end, const double* x, double* f,
                    Lame lame, bool corotational, int iterations) noexcept {
#if defined(STAB_HAVE_AVX2_CLONE)
    if (use_avx2())
        return blocks_avx2(blocks, begin, end, x, f, lame, corotational, iterations);
#endif
    return blocks_baseline(blocks, begin, end, x, f, lame, corotational, iterations);
}

void block_rotations(ElementBlocks& blocks, const double* x, int iterations) noexcept {
#if defined(STAB_HAVE_AVX2_CLONE)
    if (use_avx2())
        return rotations_avx2(blocks, x, iterations);
#endif
    rotations_baseline(blocks, x, iterations);
}

void block_product(const ElementBlocks& blocks, std::size_t begin, std::size_t end, const double* w,
                   double* out, Lame lame, bool corotational) noexcept {
#if defined(STAB_HAVE_AVX2_CLONE)
    if (use_avx2())
        return product_avx2(blocks, begin, end, w, out, lame, corotational);
#endif
    product_baseline(blocks, begin, end, w, out, lame, corotational);
}

namespace {
STAB_INLINE void filtered_rotation(FilteredElements& fe, std::size_t e, const double* x, int iterations,
                                   double r[9]) {
    const std::int32_t* nd = &fe.nodes[e * 4];
    double xc[4][3];
    for (int c = 0; c < 4; ++c)
        for (int a = 0; a < 3; ++a)
            xc[c][a] = x[3 * static_cast<std::size_t>(nd[c]) + a];
    double f[9];
    double* q = &fe.quat[e * 4];
    deformation_gradient(xc, &fe.grad[e * 9], f);
    for (int it = 0; it < iterations; ++it)
        refine(f, q);
    renormalize(q);
    quat_to_matrix(q, r);
}

// Group k's shape match A = Σ x gᵀ over its patch (Σ g = 0, so the current centroid drops out).
// The positions are taken relative to the patch's first node, so that the rounding of Σ g does
// not turn a translation of the patch into a rotation.
STAB_INLINE void shape_match(const FilteredElements& fe, std::size_t k, const double* x, double a[9]) {
    std::fill(a, a + 9, 0.0);
    const double* origin = x + 3 * static_cast<std::size_t>(fe.patch_node[fe.patch_offset[k]]);
    for (std::uint32_t j = fe.patch_offset[k]; j < fe.patch_offset[k + 1]; ++j) {
        const double* p = x + 3 * static_cast<std::size_t>(fe.patch_node[j]);
        const double* g = &fe.patch_g[3 * static_cast<std::size_t>(j)];
        for (int i = 0; i < 3; ++i)
            for (int b = 0; b < 3; ++b)
                a[i * 3 + b] += (p[i] - origin[i]) * g[b];
    }
}

// B⁻¹ of the polar condition's derivative at S = Rᵀ A (FilteredElements::group_binv), zero where B
// is not safely positive definite: the torque's reaction then adds nothing.
template <class T>
STAB_INLINE void polar_inverse_or_zero(const T r[9], const T a[9], T binv[9]) {
    T sm[9];
    rt_times(r, a, sm);
    const PolarHessian<T> h = polar_hessian(sm);
    const T one = T{} + 1.0, zero{};
    const T inv = one / sel(h.positive, h.det, one);
    const T c[9] = {h.c00, h.c01, h.c02, h.c01, h.c11, h.c12, h.c02, h.c12, h.c22};
    for (int i = 0; i < 9; ++i)
        binv[i] = sel(h.positive, c[i] * inv, zero);
}

// Up to four refinements of q towards the polar factor of the shape match a, or `iterations` if
// more, until R is that polar factor to rounding: the forces take it for that
// (group_torque_reaction), and a group is one 3 × 3 polar decomposition. A lane stops once
// Newton's step is under 1e-8 rad (the error after it is of order 1e-16); the others go on.
template <class T>
STAB_INLINE void refine_to_polar(const T a[9], T q[4], int iterations) {
    auto active = gt(T{} + 1.0, T{});
    for (int it = 0; it < std::max(iterations, 4); ++it) {
        T next[4] = {q[0], q[1], q[2], q[3]}, step{};
        refine(a, next, &step);
        for (int i = 0; i < 4; ++i)
            q[i] = sel(active, next[i], q[i]);
        active = both(active, gt(step, T{} + 1e-8));
        bool any = false;
        if constexpr (std::is_same_v<T, double>)
            any = active;
        else
            for (int l = 0; l < lanes; ++l)
                any = any || active[l] != 0;
        if (!any)
            break;
    }
    renormalize(q);
}

// Group k's rotation from its patch's shape match, refined from its first member's quaternion,
// written to every member, and its B⁻¹ to group_binv.
STAB_INLINE void group_rotation(FilteredElements& fe, std::size_t k, const double* x, int iterations) {
    double a[9];
    shape_match(fe, k, x, a);
    const auto lead = static_cast<std::size_t>(fe.group_member[fe.group_offset[k]]);
    double* q = &fe.quat[lead * 4];
    refine_to_polar(a, q, iterations);
    double r[9];
    quat_to_matrix(q, r);
    polar_inverse_or_zero(r, a, &fe.group_binv[9 * k]);
    for (std::uint32_t j = fe.group_offset[k]; j < fe.group_offset[k + 1]; ++j) {
        const auto e = static_cast<std::size_t>(fe.group_member[j]);
        std::copy(q, q + 4, &fe.quat[e * 4]);
        std::copy(r, r + 9, &fe.rotation[e * 9]);
    }
}

// Whether groups k0 .. k0 + lanes − 1 are all corner groups (FilteredElements::corner_group).
STAB_INLINE bool corner_lanes(const FilteredElements& fe, std::size_t k0) {
    for (std::size_t k = k0; k < k0 + lanes; ++k)
        if (!fe.corner_group(k))
            return false;
    return true;
}

// group_rotation for `lanes` corner groups at once: the shape matches lane by lane, then the
// polar refinement, the rotation and B⁻¹ in vector lanes.
STAB_INLINE void corner_group_rotations(FilteredElements& fe, std::size_t k0, const double* x,
                                        int iterations) {
    alignas(64) double ab[9][lanes], qb[4][lanes];
    for (int l = 0; l < lanes; ++l) {
        const std::size_t k = k0 + static_cast<std::size_t>(l);
        double a[9];
        shape_match(fe, k, x, a);
        for (int i = 0; i < 9; ++i)
            ab[i][l] = a[i];
        const double* q = &fe.quat[4 * static_cast<std::size_t>(fe.group_member[fe.group_offset[k]])];
        for (int i = 0; i < 4; ++i)
            qb[i][l] = q[i];
    }
    vd a[9], q[4], r[9], binv[9];
    for (int i = 0; i < 9; ++i)
        a[i] = load(ab[i]);
    for (int i = 0; i < 4; ++i)
        q[i] = load(qb[i]);
    refine_to_polar(a, q, iterations);
    quat_to_matrix(q, r);
    polar_inverse_or_zero(r, a, binv);
    for (int l = 0; l < lanes; ++l) {
        const std::size_t k = k0 + static_cast<std::size_t>(l);
        const auto e = static_cast<std::size_t>(fe.group_member[fe.group_offset[k]]);
        for (int i = 0; i < 4; ++i)
            fe.quat[4 * e + static_cast<std::size_t>(i)] = q[i][l];
        for (int i = 0; i < 9; ++i) {
            fe.rotation[9 * e + static_cast<std::size_t>(i)] = r[i][l];
            fe.group_binv[9 * k + static_cast<std::size_t>(i)] = binv[i][l];
        }
    }
}

STAB_INLINE void all_filtered_rotations(FilteredElements& fe, const double* x, int iterations) {
    const std::size_t groups = fe.group_count();
    if (groups > 0) {
        fe.group_binv.resize(9 * groups);
        std::size_t k = 0;
        for (; k + lanes <= groups; k += lanes) {
            if (corner_lanes(fe, k)) {
                corner_group_rotations(fe, k, x, iterations);
            } else {
                for (std::size_t j = k; j < k + lanes; ++j)
                    group_rotation(fe, j, x, iterations);
            }
        }
        for (; k < groups; ++k)
            group_rotation(fe, k, x, iterations);
    } else {
        for (std::size_t e = 0; e < fe.count; ++e)
            filtered_rotation(fe, e, x, iterations, &fe.rotation[e * 9]);
    }
}

// g = K u with K element e's stored matrix, as Σj (row j of K) uj: K is symmetric to the bit
// (symmetrize_stiffness), and the rows are contiguous, so each j is three vector multiply-adds.
STAB_INLINE void stored_product(const FilteredElements& fe, std::size_t e, const double u[12], double g[12]) {
    static_assert(lanes == 4, "a row of 12 is three vectors");
    const double* k = &fe.stiffness[e * 144];
    vd g4[3] = {};
    for (int j = 0; j < 12; ++j)
        for (int b = 0; b < 3; ++b)
            g4[b] += load(k + 12 * j + 4 * b) * u[j];
    for (int b = 0; b < 3; ++b)
        store(g + 4 * b, g4[b]);
}

// g = Ke u for element e's elastic stiffness, matrix-free: with the displacement gradient
// G = Σi (ui − u0) ∇Niᵀ and the linear stress σ of sym(G), gi = V σ ∇Ni and g0 = −Σ gi, the
// unfiltered kernel's arithmetic (product_impl) for one element; V is the rest volume
// (FilteredElements::volume, element::signed_volume at load, as fill_lane stores it for the blocks).
STAB_INLINE void elastic_product(const FilteredElements& fe, std::size_t e, const double u[12],
                                 double g[12]) {
    const double* gr = &fe.grad[e * 9];  // ∇N1, ∇N2, ∇N3
    const double volume = fe.volume[e];
    double grad_u[9];  // row a, column b: ∂u_a/∂X_b
    deformation_gradient(reinterpret_cast<const double(*)[3]>(u), gr, grad_u);
    double sg[9], unused;
    small_strain_stress(grad_u, 0.0, fe.lame, sg, unused);
    for (int a = 0; a < 3; ++a)
        g[a] = 0;
    for (int i = 1; i < 4; ++i)
        for (int a = 0; a < 3; ++a) {
            const double* n = gr + 3 * (i - 1);
            const double gi = volume * (sg[3 * a] * n[0] + sg[3 * a + 1] * n[1] + sg[3 * a + 2] * n[2]);
            g[3 * i + a] = gi;
            g[a] -= gi;
        }
}

// Element e's stored stiffness applied in its frame: u = Reᵀ ve − x0e when `displacement` (the
// positions' displacement, corner_displacements), u = Reᵀ ve otherwise (a product; Re = I when
// not corotational), g = K u, and sign · Re g added into out at its corners; ½ uᵀ g is added to
// energy, and Σc uc × gc to torque where given (group_torque_reaction).
STAB_INLINE void filtered_apply(const FilteredElements& fe, std::size_t e, const double* v, bool displacement,
                                bool corotational, double sign, double* out, double& energy,
                                double* torque = nullptr) {
    const std::int32_t* nd = &fe.nodes[e * 4];
    const double* r = &fe.rotation[e * 9];
    static constexpr double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double u[12];
    if (displacement) {
        corner_displacements(fe, e, corotational ? r : identity, v, u);
    } else {
        for (int c = 0; c < 4; ++c) {
            const double* p = v + 3 * static_cast<std::size_t>(nd[c]);
            for (int a = 0; a < 3; ++a)
                u[c * 3 + a] = corotational ? r[a] * p[0] + r[3 + a] * p[1] + r[6 + a] * p[2] : p[a];
        }
    }
    double g[12];
    if (fe.elastic_stiffness)
        elastic_product(fe, e, u, g);
    else
        stored_product(fe, e, u, g);
    for (int i = 0; i < 12; ++i)
        energy += 0.5 * u[i] * g[i];
    for (int c = 0; c < 4; ++c) {
        double* p = out + 3 * static_cast<std::size_t>(nd[c]);
        const double* gc = g + 3 * c;
        for (int a = 0; a < 3; ++a)
            p[a] += sign *
                    (corotational ? r[a * 3] * gc[0] + r[a * 3 + 1] * gc[1] + r[a * 3 + 2] * gc[2] : gc[a]);
    }
    if (torque)
        for (int c = 0; c < 4; ++c) {
            // u × g, not (u + X) × g: without the rounding of Σ X × g, large for a stiff element
            const double* uc = u + 3 * c;
            const double* gc = g + 3 * c;
            torque[0] += uc[1] * gc[2] - uc[2] * gc[1];
            torque[1] += uc[2] * gc[0] - uc[0] * gc[2];
            torque[2] += uc[0] * gc[1] - uc[1] * gc[0];
        }
}

// The patch rotation's share of a group's forces. The filtered energy E = Σ ½ ueᵀ K'e ue, with
// ue = Rᵀ xe − Xe, also varies through R(x), the polar factor of the group's shape match
// A = Σn xn g̃nᵀ. With δR = R [ω]×, δE = −ω·T, T = Σ (Rᵀ xc) × gc over the members' corners
// (g = K'u; filtered_apply sums it), which is Σ uc × gc since Σ Xc × gc = 0 (K' annihilates the
// rest shape's rotations); the polar condition skew(Rᵀ A) = 0 gives B ω = vee(Rᵀ δA − δAᵀ R) with
// B = tr(S) I − S, S = Rᵀ A; so δE = Σn δxn · R (g̃n × q) with q = B⁻¹ T, and patch node n gets
// the force −R (g̃n × q). With it the forces are the gradient of E, and they carry no net force
// or torque. `stiffness` is K'e for the filter alone and the full Ke for the implicit treatment,
// whose velocity solve takes the removed part's share implicitly, this derivative included
// (implicit_columns.cpp; docs/stability.md, "Rotations from the patch").
STAB_INLINE void group_torque_reaction(const FilteredElements& fe, std::size_t k, const double t[3],
                                       double* fout) {
    const auto lead = static_cast<std::size_t>(fe.group_member[fe.group_offset[k]]);
    const double* r = &fe.rotation[lead * 9];  // row-major, shared by the members
    // B = tr(S) I − sym(S) of this pass's rotation (group_binv, zero where B is not safely
    // positive definite: an inverted or flattened patch, where the polar factor has no derivative).
    const double* b = &fe.group_binv[9 * k];
    const double q[3] = {b[0] * t[0] + b[1] * t[1] + b[2] * t[2], b[3] * t[0] + b[4] * t[1] + b[5] * t[2],
                         b[6] * t[0] + b[7] * t[1] + b[8] * t[2]};
    if (q[0] == 0 && q[1] == 0 && q[2] == 0)
        return;
    for (std::uint32_t j = fe.patch_offset[k]; j < fe.patch_offset[k + 1]; ++j) {
        const double* g = &fe.patch_g[3 * static_cast<std::size_t>(j)];
        const double w[3] = {g[1] * q[2] - g[2] * q[1], g[2] * q[0] - g[0] * q[2], g[0] * q[1] - g[1] * q[0]};
        double* f = fout + 3 * static_cast<std::size_t>(fe.patch_node[j]);
        for (int i = 0; i < 3; ++i)
            f[i] -= r[i * 3] * w[0] + r[i * 3 + 1] * w[1] + r[i * 3 + 2] * w[2];
    }
}

STAB_INLINE double filtered_impl(FilteredElements& fe, const double* x, double* fout, bool corotational,
                                 int iterations) {
    double energy = 0;
    if (corotational)
        all_filtered_rotations(fe, x, iterations);
    if (!corotational || fe.group_count() == 0) {
        for (std::size_t e = 0; e < fe.count; ++e)
            filtered_apply(fe, e, x, true, corotational, -1.0, fout, energy);
        return energy;
    }
    for (std::size_t k = 0; k < fe.group_count(); ++k) {
        double t[3] = {0, 0, 0};
        for (std::uint32_t j = fe.group_offset[k]; j < fe.group_offset[k + 1]; ++j)
            filtered_apply(fe, static_cast<std::size_t>(fe.group_member[j]), x, true, true, -1.0, fout,
                           energy, t);
        group_torque_reaction(fe, k, t, fout);
    }
    return energy;
}

double filtered_baseline(FilteredElements& fe, const double* x, double* f, bool corot, int it) {
    return filtered_impl(fe, x, f, corot, it);
}
#if defined(STAB_HAVE_AVX2_CLONE)
__attribute__((target("avx2,fma"))) double filtered_avx2(FilteredElements& fe, const double* x, double* f,
                                                         bool corot, int it) {
    return filtered_impl(fe, x, f, corot, it);
}
#endif
}  // namespace

double filtered_forces(FilteredElements& fe, const double* x, double* fout, bool corotational,
                       int iterations) noexcept {
#if defined(STAB_HAVE_AVX2_CLONE)
    if (use_avx2())
        return filtered_avx2(fe, x, fout, corotational, iterations);
#endif
    return filtered_baseline(fe, x, fout, corotational, iterations);
}

void filtered_product(const FilteredElements& fe, const double* w, double* out, bool corotational) noexcept {
    double unused = 0;
    for (std::size_t e = 0; e < fe.count; ++e)
        filtered_apply(fe, e, w, false, corotational, 1.0, out, unused);
}

void filtered_rotations(FilteredElements& fe, const double* x, int iterations) noexcept {
    all_filtered_rotations(fe, x, iterations);
}

}  // namespace stab::runtime::detail
