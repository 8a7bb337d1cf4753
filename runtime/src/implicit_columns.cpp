// SPDX-License-Identifier: MIT
// The implicit treatment with rotations from the patch: the rotation's derivative in the
// implicit matrix (docs/stability.md, "The rotation's derivative in the implicit matrix").
//
// Why: with a group's rotation R(x) taken from its patch, the removed energy ½ Σ ueᵀ ΔKe ue,
// ue = Rᵀ xe − Xe, varies through R too. Its gradient has a torque term on the patch nodes,
// and that term is as stiff as ΔKe: left explicit it diverges on a 10⁻¹² sliver, left out the
// forces are not a gradient and turn a free body. So the force pass keeps the full Ke's
// torque, and the velocity solve takes the Gauss-Newton matrix Σ Jeᵀ ΔKe Je, with
// δue = Rᵀ δxe + ue × ω and ω = B⁻¹ Σn g̃n × (Rᵀ δxn) (FilteredElements::group_binv): column m of
// √σΔt Jeᵀ We is √σΔt R wm at the corners plus R (pm × g̃n) at every free patch node n,
// pm = √σΔt B⁻¹ Σc wm,c × ue,c. The products never form the patch part: per group,
// Ω = Σn g̃n × (Rᵀ xn) gives each column's share pm · Ω, and P = Σm tm pm scatters back as
// R (P × g̃n). Also here: the columns' dot products and scatter (column_dots, column_scatter),
// with or without the patch terms, for the prescribed corners' share of the right-hand side.
#include <algorithm>
#include <cmath>

#include "forces.hpp"
#include "implicit.hpp"

namespace stab::runtime::detail {

namespace {

inline void cross(const double a[3], const double b[3], double out[3]) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

// y = Rᵀ x, R row-major.
inline void rt_apply(const double* r, const double* x, double* y) {
    for (int a = 0; a < 3; ++a)
        y[a] = r[a] * x[0] + r[3 + a] * x[1] + r[6 + a] * x[2];
}

// y += R x.
inline void r_add(const double* r, const double* x, double* y) {
    for (int a = 0; a < 3; ++a)
        y[a] += r[3 * a] * x[0] + r[3 * a + 1] * x[1] + r[3 * a + 2] * x[2];
}

}  // namespace

void ImplicitRemovedStiffness::setup_patch() noexcept {
    const FilteredElements& f = *m_filtered;
    m_patch = f.group_count() > 0;
    if (!m_patch)
        return;
    m_patch_local.assign(f.patch_node.size(), -1);
    for (std::size_t j = 0; j < f.patch_node.size(); ++j) {
        const auto it = std::lower_bound(m_nodes.begin(), m_nodes.end(), f.patch_node[j]);
        if (it != m_nodes.end() && *it == f.patch_node[j])
            m_patch_local[j] = static_cast<std::int32_t>(it - m_nodes.begin());
    }
    // Each corner's entry in its group's patch (the patch holds every member's corners, sorted).
    m_corner_patch.assign(4 * f.count, -1);
    for (std::size_t k = 0; k < f.group_count(); ++k) {
        const auto first = f.patch_node.begin() + f.patch_offset[k];
        const auto last = f.patch_node.begin() + f.patch_offset[k + 1];
        for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j) {
            const auto e = static_cast<std::size_t>(f.group_member[j]);
            for (std::size_t c = 0; c < 4; ++c) {
                const auto it = std::lower_bound(first, last, f.nodes[4 * e + c]);
                m_corner_patch[4 * e + c] = static_cast<std::int32_t>(it - f.patch_node.begin());
            }
        }
        // A free node of the patch that is no member's corner takes the group's frame in the
        // rest-frame preconditioner.
        const std::int32_t lead = f.group_member[f.group_offset[k]];
        for (std::uint32_t j = f.patch_offset[k]; j < f.patch_offset[k + 1]; ++j)
            if (m_patch_local[j] >= 0 && m_node_element[static_cast<std::size_t>(m_patch_local[j])] < 0)
                m_node_element[static_cast<std::size_t>(m_patch_local[j])] = lead;
    }
    m_lever_w.assign(3 * (m_w.size() / 12), 0.0);
    m_lever.assign(m_lever_w.size(), 0.0);
    m_folded = true;
    for (std::size_t k = 0; k < f.group_count() && m_folded; ++k)
        m_folded = f.corner_group(k);
    m_uf.assign(m_folded ? m_u.size() : 0, 0.0);
}

void ImplicitRemovedStiffness::fold_levers(const StepState& s) noexcept {
    const FilteredElements& f = *s.filtered;
    for (std::size_t k = 0; k < f.group_count(); ++k) {
        const auto e = static_cast<std::size_t>(f.group_member[f.group_offset[k]]);
        const double* r = &f.rotation[9 * e];
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m)
            for (std::size_t c = 0; c < 4; ++c) {
                double t[3];
                cross(&m_lever[3 * m], &f.patch_g[3 * static_cast<std::size_t>(m_corner_patch[4 * e + c])],
                      t);
                double* col = &m_uf[12 * m + 3 * c];
                for (std::size_t a = 0; a < 3; ++a)
                    col[a] = m_u[12 * m + 3 * c + a];
                r_add(r, t, col);
            }
    }
}

void ImplicitRemovedStiffness::patch_levers(const StepState& s) noexcept {
    const FilteredElements& f = *s.filtered;
    const double h = std::sqrt(m_sigma) * s.dt;
    for (std::size_t k = 0; k < f.group_count(); ++k) {
        // B⁻¹ of the force pass at these positions (the step's forces come just before its
        // velocity solve; group_binv is zero where B is not safely positive definite)
        const double* binv = &f.group_binv[9 * k];
        const bool ok = std::any_of(binv, binv + 9, [](double b) { return b != 0; });
        for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j) {
            const auto e = static_cast<std::size_t>(f.group_member[j]);
            const double* r = &f.rotation[9 * e];
            double u[12];  // ue = Rᵀ xe − Xe, up to a translation
            corner_displacements(f, e, r, s.x.data(), u);
            for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                double* pw = &m_lever_w[3 * m];
                double tau[3] = {0, 0, 0};
                for (int c = 0; c < 4 && ok; ++c) {
                    double t[3];
                    cross(&m_w[12 * m + static_cast<std::size_t>(3 * c)], u + 3 * c, t);
                    for (int a = 0; a < 3; ++a)
                        tau[a] += t[a];
                }
                for (int a = 0; a < 3; ++a) {
                    pw[a] =
                        ok ? binv[3 * a] * tau[0] + binv[3 * a + 1] * tau[1] + binv[3 * a + 2] * tau[2] : 0.0;
                    m_lever[3 * m + static_cast<std::size_t>(a)] = h * pw[a];
                }
            }
        }
    }
}

void ImplicitRemovedStiffness::patch_omega(std::size_t k, const double* x, double omega[3]) const noexcept {
    const FilteredElements& f = *m_filtered;
    const double* r = &f.rotation[9 * static_cast<std::size_t>(f.group_member[f.group_offset[k]])];
    omega[0] = omega[1] = omega[2] = 0;
    if (!x)
        return;
    for (std::uint32_t j = f.patch_offset[k]; j < f.patch_offset[k + 1]; ++j) {
        const std::int32_t l = m_patch_local[j];
        if (l < 0)
            continue;
        double xr[3], t[3];
        rt_apply(r, &x[3 * static_cast<std::size_t>(l)], xr);
        cross(&f.patch_g[3 * static_cast<std::size_t>(j)], xr, t);
        for (int a = 0; a < 3; ++a)
            omega[a] += t[a];
    }
}

void ImplicitRemovedStiffness::column_dots(const double* x, const double* w, double* out) const noexcept {
    const FilteredElements& f = *m_filtered;
    auto element = [&](std::size_t e, const double omega[3]) {
        const std::int32_t* loc = &m_local[4 * e];
        double xe[12];
        for (int b = 0; b < 4; ++b)
            for (int a = 0; a < 3; ++a)
                xe[3 * b + a] = (x && loc[b] >= 0 ? x[3 * static_cast<std::size_t>(loc[b]) + a] : 0.0) +
                                (w ? w[12 * e + static_cast<std::size_t>(3 * b + a)] : 0.0);
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
            const double* u = &m_u[12 * m];
            double t = 0;
            if (omega)
                t = m_lever[3 * m] * omega[0] + m_lever[3 * m + 1] * omega[1] + m_lever[3 * m + 2] * omega[2];
            for (int q = 0; q < 12; ++q)
                t += u[q] * xe[q];
            out[m] = t;
        }
    };
    if (!m_patch) {
        for (std::size_t e = 0; e < f.count; ++e)
            element(e, nullptr);
        return;
    }
    for (std::size_t k = 0; k < f.group_count(); ++k) {
        double omega[3];
        patch_omega(k, x, omega);
        for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j)
            element(static_cast<std::size_t>(f.group_member[j]), omega);
    }
}

void ImplicitRemovedStiffness::column_scatter(const double* coef, double* y) const noexcept {
    const FilteredElements& f = *m_filtered;
    auto element = [&](std::size_t e, double* big_p) {
        const std::int32_t* loc = &m_local[4 * e];
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
            const double* u = &m_u[12 * m];
            for (int b = 0; b < 4; ++b) {
                if (loc[b] < 0)
                    continue;
                double* yb = &y[3 * static_cast<std::size_t>(loc[b])];
                for (int a = 0; a < 3; ++a)
                    yb[a] += coef[m] * u[3 * b + a];
            }
            if (big_p)
                for (int a = 0; a < 3; ++a)
                    big_p[a] += coef[m] * m_lever[3 * m + static_cast<std::size_t>(a)];
        }
    };
    if (!m_patch) {
        for (std::size_t e = 0; e < f.count; ++e)
            element(e, nullptr);
        return;
    }
    for (std::size_t k = 0; k < f.group_count(); ++k) {
        double big_p[3] = {0, 0, 0};
        for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j)
            element(static_cast<std::size_t>(f.group_member[j]), big_p);
        patch_spread(k, big_p, y);
    }
}

void ImplicitRemovedStiffness::patch_spread(std::size_t k, const double big_p[3], double* y) const noexcept {
    const FilteredElements& f = *m_filtered;
    const double* r = &f.rotation[9 * static_cast<std::size_t>(f.group_member[f.group_offset[k]])];
    for (std::uint32_t j = f.patch_offset[k]; j < f.patch_offset[k + 1]; ++j) {
        const std::int32_t l = m_patch_local[j];
        if (l < 0)
            continue;
        double t[3];
        cross(big_p, &f.patch_g[3 * static_cast<std::size_t>(j)], t);
        r_add(r, t, &y[3 * static_cast<std::size_t>(l)]);
    }
}

void ImplicitRemovedStiffness::patch_product(const double* x, double* y) const noexcept {
    m_dots.resize(m_lever.size() / 3);
    column_dots(x, nullptr, m_dots.data());
    column_scatter(m_dots.data(), y);
}

void ImplicitRemovedStiffness::patch_column(std::size_t k, std::size_t e, std::uint32_t m,
                                            std::vector<double>& col) const noexcept {
    const FilteredElements& f = *m_filtered;
    const double* r = &f.rotation[9 * e];
    const std::uint32_t first = f.patch_offset[k], np = f.patch_offset[k + 1] - first;
    col.assign(3 * np, 0.0);
    const double* p = &m_lever[3 * m];
    for (std::uint32_t j = 0; j < np; ++j) {
        double t[3];
        cross(p, &f.patch_g[3 * static_cast<std::size_t>(first + j)], t);
        r_add(r, t, &col[3 * j]);
    }
    for (std::size_t c = 0; c < 4; ++c) {
        const auto j = static_cast<std::size_t>(m_corner_patch[4 * e + c] - static_cast<std::int32_t>(first));
        for (std::size_t a = 0; a < 3; ++a)
            col[3 * j + a] += m_u[12 * m + 3 * c + a];
    }
}

void ImplicitRemovedStiffness::patch_block_jacobi() noexcept {
    const FilteredElements& f = *m_filtered;
    for (std::size_t k = 0; k < f.group_count(); ++k)
        for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j) {
            const auto e = static_cast<std::size_t>(f.group_member[j]);
            for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                patch_column(k, e, m, m_column);
                for (std::uint32_t n = f.patch_offset[k]; n < f.patch_offset[k + 1]; ++n) {
                    const std::int32_t l = m_patch_local[n];
                    if (l < 0)
                        continue;
                    const double* c = &m_column[3 * static_cast<std::size_t>(n - f.patch_offset[k])];
                    double* pb = &m_prec[9 * static_cast<std::size_t>(l)];
                    for (int a = 0; a < 3; ++a)
                        for (int b = 0; b < 3; ++b)
                            pb[3 * a + b] += c[a] * c[b];
                }
            }
        }
}

double ImplicitRemovedStiffness::patch_added_energy(std::span<const double> v) const noexcept {
    const FilteredElements& f = *m_filtered;
    double sum = 0;
    for (std::size_t k = 0; k < f.group_count(); ++k) {
        const double* r = &f.rotation[9 * static_cast<std::size_t>(f.group_member[f.group_offset[k]])];
        double omega[3] = {0, 0, 0};
        for (std::uint32_t j = f.patch_offset[k]; j < f.patch_offset[k + 1]; ++j) {
            if (m_patch_local[j] < 0)
                continue;
            double vr[3], t[3];
            rt_apply(r, &v[3 * static_cast<std::size_t>(f.patch_node[j])], vr);
            cross(&f.patch_g[3 * static_cast<std::size_t>(j)], vr, t);
            for (int a = 0; a < 3; ++a)
                omega[a] += t[a];
        }
        for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j) {
            const auto e = static_cast<std::size_t>(f.group_member[j]);
            double local[12];  // Rᵀ ve
            for (std::size_t c = 0; c < 4; ++c)
                rt_apply(r, &v[3 * static_cast<std::size_t>(f.nodes[4 * e + c])], local + 3 * c);
            for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                const double* pw = &m_lever_w[3 * m];
                double t = pw[0] * omega[0] + pw[1] * omega[1] + pw[2] * omega[2];
                for (int q = 0; q < 12; ++q)
                    t += m_w[12 * m + static_cast<std::size_t>(q)] * local[q];
                sum += t * t;
            }
        }
    }
    return sum;
}

}  // namespace stab::runtime::detail
