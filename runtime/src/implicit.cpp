#include "implicit.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include <cholmod.h>

#include "forces.hpp"

namespace stab::runtime::detail {

struct ImplicitRemovedStiffness::Cholmod {
    cholmod_common c{};
    cholmod_sparse* a = nullptr;
    cholmod_factor* l = nullptr;
    cholmod_dense* b = nullptr;
    cholmod_dense* x = nullptr;
    cholmod_dense* y = nullptr;
    cholmod_dense* e = nullptr;
    Cholmod() {
        cholmod_start(&c);
        c.print = 0;
    }
    ~Cholmod() {
        cholmod_free_dense(&b, &c);
        cholmod_free_dense(&x, &c);
        cholmod_free_dense(&y, &c);
        cholmod_free_dense(&e, &c);
        cholmod_free_factor(&l, &c);
        cholmod_free_sparse(&a, &c);
        cholmod_finish(&c);
    }
};

ImplicitRemovedStiffness::~ImplicitRemovedStiffness() = default;

std::unique_ptr<ImplicitRemovedStiffness> ImplicitRemovedStiffness::create(const FilteredElements& filtered,
                                                                           std::vector<double> removed,
                                                                           std::span<const double> mass,
                                                                           std::span<const double> inv_mass,
                                                                           const ImplicitSettings& settings,
                                                                           double stability_radius, std::string& error) {
    std::unique_ptr<ImplicitRemovedStiffness> t(new ImplicitRemovedStiffness());
    const std::size_t ne = filtered.count;
    if (removed.size() != 144 * ne) {
        error = "implicit treatment: 144 removed-stiffness values per filtered element expected";
        return nullptr;
    }
    t->m_settings = settings;
    const double c = stability_radius;
    if (settings.scheme != ImplicitScheme::trapezoidal && !(c * c >= 2)) {
        error = "implicit treatment: the midpoint and backward schemes need a stability radius c >= sqrt(2) (c = " +
                std::to_string(c) + " with this damping and dt); use the trapezoidal scheme";
        return nullptr;
    }
    t->m_sigma = settings.scheme == ImplicitScheme::trapezoidal ? 1.0 / (c * c)
                 : settings.scheme == ImplicitScheme::midpoint  ? 0.5
                                                                : 1.0;
    t->m_filtered = &filtered;
    t->m_removed = std::move(removed);
    t->m_rot.assign(144 * ne, 0.0);
    t->m_vold.assign(12 * ne, 0.0);
    t->m_local.assign(4 * ne, -1);

    // Local numbering of the free nodes of the filtered elements, in ascending global order.
    std::vector<std::int32_t> nodes;
    for (std::size_t i = 0; i < 4 * ne; ++i) {
        const std::int32_t n = filtered.nodes[i];
        if (inv_mass[static_cast<std::size_t>(n)] > 0) nodes.push_back(n);
    }
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    t->m_nodes = nodes;
    for (std::size_t i = 0; i < 4 * ne; ++i) {
        const auto it = std::lower_bound(nodes.begin(), nodes.end(), filtered.nodes[i]);
        if (it != nodes.end() && *it == filtered.nodes[i]) t->m_local[i] = static_cast<std::int32_t>(it - nodes.begin());
    }
    const std::size_t nl = nodes.size(), n3 = 3 * nl;
    t->m_mass.resize(nl);
    for (std::size_t i = 0; i < nl; ++i) t->m_mass[i] = mass[static_cast<std::size_t>(nodes[i])];
    for (auto* v : {&t->m_rhs, &t->m_sol, &t->m_r, &t->m_z, &t->m_p, &t->m_q}) v->assign(n3, 0.0);
    t->m_prec.assign(9 * nl, 0.0);
    if (nl == 0) return t;

    // Automatic: the conjugate gradient, measured faster than CHOLMOD's per-step refactorisation
    // on every sample (docs/accuracy.md).
    if (settings.solver != ImplicitSolver::cholmod) return t;

    // CHOLMOD: the upper triangle of the 3×3-block pattern of node pairs sharing an element,
    // in compressed columns with sorted rows; a slot per (element, row, column) entry.
    std::map<std::pair<std::int32_t, std::int32_t>, std::int32_t> entry;  // (col, row) → slot
    for (std::size_t e = 0; e < ne; ++e)
        for (int a = 0; a < 4; ++a) {
            const std::int32_t la = t->m_local[4 * e + static_cast<std::size_t>(a)];
            if (la < 0) continue;
            for (int b = 0; b < 4; ++b) {
                const std::int32_t lb = t->m_local[4 * e + static_cast<std::size_t>(b)];
                if (lb < 0) continue;
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) {
                        const std::int32_t row = 3 * la + i, col = 3 * lb + j;
                        if (row <= col) entry.emplace(std::pair{col, row}, 0);
                    }
            }
        }
    for (std::size_t i = 0; i < n3; ++i) entry.emplace(std::pair{static_cast<std::int32_t>(i), static_cast<std::int32_t>(i)}, 0);
    std::int32_t next = 0;
    for (auto& [key, slot] : entry) slot = next++;
    t->m_slot.assign(144 * ne, -1);
    for (std::size_t e = 0; e < ne; ++e)
        for (int a = 0; a < 4; ++a) {
            const std::int32_t la = t->m_local[4 * e + static_cast<std::size_t>(a)];
            if (la < 0) continue;
            for (int b = 0; b < 4; ++b) {
                const std::int32_t lb = t->m_local[4 * e + static_cast<std::size_t>(b)];
                if (lb < 0) continue;
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) {
                        const std::int32_t row = 3 * la + i, col = 3 * lb + j;
                        if (row <= col)
                            t->m_slot[144 * e + static_cast<std::size_t>(12 * (3 * a + i) + 3 * b + j)] = entry[{col, row}];
                    }
            }
        }
    t->m_diag_slot.resize(n3);
    for (std::size_t i = 0; i < n3; ++i)
        t->m_diag_slot[i] = entry[{static_cast<std::int32_t>(i), static_cast<std::int32_t>(i)}];

    t->m_cholmod = std::make_unique<Cholmod>();
    Cholmod& ch = *t->m_cholmod;
    ch.c.supernodal = CHOLMOD_AUTO;
    ch.c.nmethods = 1;
    ch.c.method[0].ordering = CHOLMOD_AMD;
    ch.a = cholmod_allocate_sparse(n3, n3, entry.size(), 1, 1, 1, CHOLMOD_REAL, &ch.c);
    ch.b = cholmod_zeros(n3, 1, CHOLMOD_REAL, &ch.c);
    if (!ch.a || !ch.b) {
        error = "implicit treatment: CHOLMOD could not allocate the matrix";
        return nullptr;
    }
    auto* colp = static_cast<int*>(ch.a->p);
    auto* rowi = static_cast<int*>(ch.a->i);
    std::fill_n(colp, n3 + 1, 0);
    std::size_t k = 0;
    for (const auto& [key, slot] : entry) {
        ++colp[static_cast<std::size_t>(key.first) + 1];
        rowi[k++] = key.second;
    }
    for (std::size_t c = 0; c < n3; ++c) colp[c + 1] += colp[c];
    std::fill_n(static_cast<double*>(ch.a->x), entry.size(), 1.0);
    ch.l = cholmod_analyze(ch.a, &ch.c);
    if (!ch.l || ch.c.status < CHOLMOD_OK) {
        error = "implicit treatment: CHOLMOD's analysis failed";
        return nullptr;
    }
    return t;
}

void ImplicitRemovedStiffness::before_kick(StepState& s) noexcept {
    if (m_settings.scheme == ImplicitScheme::backward || m_have_old) return;
    m_have_old = true;
    const FilteredElements& f = *s.filtered;
    for (std::size_t i = 0; i < 4 * f.count; ++i)
        for (int a = 0; a < 3; ++a)
            m_vold[3 * i + static_cast<std::size_t>(a)] = s.v[3 * static_cast<std::size_t>(f.nodes[i]) + static_cast<std::size_t>(a)];
}

void ImplicitRemovedStiffness::rotated_blocks(const StepState& s) noexcept {
    const FilteredElements& f = *s.filtered;
    const double h2 = m_sigma * s.dt * s.dt;
    for (std::size_t e = 0; e < f.count; ++e) {
        const double* r = &f.rotation[9 * e];  // row-major
        const double* d = &m_removed[144 * e];
        double* out = &m_rot[144 * e];
        // Block (a, b): R D_ab Rᵀ.
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) {
                double t[9];  // D_ab Rᵀ
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) {
                        double sum = 0;
                        for (int k = 0; k < 3; ++k) sum += d[12 * (3 * a + i) + 3 * b + k] * r[3 * j + k];
                        t[3 * i + j] = sum;
                    }
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j) {
                        double sum = 0;
                        for (int k = 0; k < 3; ++k) sum += r[3 * i + k] * t[3 * k + j];
                        out[12 * (3 * a + i) + 3 * b + j] = h2 * sum;
                    }
            }
    }
}

void ImplicitRemovedStiffness::after_kick(StepState& s, ProjectionReport& rep) noexcept {
    rep = {};
    const std::size_t nl = m_nodes.size();
    if (nl == 0) return;
    rotated_blocks(s);
    const FilteredElements& f = *s.filtered;

    // b = M v* + B v₋ − B_·p v⁺_p, B = σΔt²ΔK_rot (the v₋ term not for the backward scheme;
    // fixed nodes keep their prescribed velocity v⁺_p).
    const bool midpoint = m_settings.scheme != ImplicitScheme::backward;
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            m_rhs[3 * i + static_cast<std::size_t>(a)] = m_mass[i] * s.v[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)];
    for (std::size_t e = 0; e < f.count; ++e) {
        double w[12];
        bool any = false;
        for (int b = 0; b < 4; ++b) {
            const bool prescribed = m_local[4 * e + static_cast<std::size_t>(b)] < 0;
            const auto nb = static_cast<std::size_t>(f.nodes[4 * e + static_cast<std::size_t>(b)]);
            for (int j = 0; j < 3; ++j) {
                double value = midpoint ? m_vold[12 * e + static_cast<std::size_t>(3 * b + j)] : 0.0;
                if (prescribed) value -= s.v[3 * nb + static_cast<std::size_t>(j)];
                w[3 * b + j] = value;
                any = any || value != 0;
            }
        }
        if (!any) continue;
        const double* blk = &m_rot[144 * e];
        for (int a = 0; a < 4; ++a) {
            const std::int32_t la = m_local[4 * e + static_cast<std::size_t>(a)];
            if (la < 0) continue;
            for (int i = 0; i < 3; ++i) {
                double sum = 0;
                for (int q = 0; q < 12; ++q) sum += blk[12 * (3 * a + i) + q] * w[q];
                m_rhs[3 * static_cast<std::size_t>(la) + static_cast<std::size_t>(i)] += sum;
            }
        }
    }

    bool ok;
    int iterations = 1;
    if (m_cholmod) {
        ok = solve_cholmod(s);
        rep.factorizations = 1;
    } else {
        ok = solve_cg(s, iterations);
    }
    rep.iterations = iterations;
    if (!ok) {
        rep.failed = m_cholmod != nullptr;
        rep.converged = false;
        if (m_cholmod) {  // v keeps v*: the health checks see what follows
            m_have_old = false;
            return;
        }
    }
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a)
            s.v[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)] = m_sol[3 * i + static_cast<std::size_t>(a)];
    if (midpoint)
        for (std::size_t i = 0; i < 4 * f.count; ++i)
            for (int a = 0; a < 3; ++a)
                m_vold[3 * i + static_cast<std::size_t>(a)] = s.v[3 * static_cast<std::size_t>(f.nodes[i]) + static_cast<std::size_t>(a)];
}

bool ImplicitRemovedStiffness::solve_cholmod(StepState& s) noexcept {
    Cholmod& ch = *m_cholmod;
    const FilteredElements& f = *s.filtered;
    auto* ax = static_cast<double*>(ch.a->x);
    std::fill_n(ax, ch.a->nzmax, 0.0);
    for (std::size_t i = 0; i < m_nodes.size(); ++i)
        for (int a = 0; a < 3; ++a) ax[m_diag_slot[3 * i + static_cast<std::size_t>(a)]] += m_mass[i];
    for (std::size_t e = 0; e < f.count; ++e) {
        const std::int32_t* slot = &m_slot[144 * e];
        const double* blk = &m_rot[144 * e];
        for (int q = 0; q < 144; ++q)
            if (slot[q] >= 0) ax[slot[q]] += blk[q];
    }
    if (!cholmod_factorize(ch.a, ch.l, &ch.c) || ch.c.status == CHOLMOD_NOT_POSDEF) return false;
    std::copy(m_rhs.begin(), m_rhs.end(), static_cast<double*>(ch.b->x));
    if (!cholmod_solve2(CHOLMOD_A, ch.l, ch.b, nullptr, &ch.x, nullptr, &ch.y, &ch.e, &ch.c)) return false;
    const auto* xs = static_cast<const double*>(ch.x->x);
    for (std::size_t i = 0; i < m_sol.size(); ++i) {
        if (!std::isfinite(xs[i])) return false;
        m_sol[i] = xs[i];
    }
    return true;
}

bool ImplicitRemovedStiffness::solve_cg(StepState& s, int& iterations) noexcept {
    const FilteredElements& f = *s.filtered;
    const std::size_t nl = m_nodes.size(), n3 = 3 * nl;
    // y = (M + Δt² ΔK_rot) x over the free local nodes.
    auto apply = [&](const std::vector<double>& x, std::vector<double>& y) {
        for (std::size_t i = 0; i < nl; ++i)
            for (int a = 0; a < 3; ++a) y[3 * i + static_cast<std::size_t>(a)] = m_mass[i] * x[3 * i + static_cast<std::size_t>(a)];
        for (std::size_t e = 0; e < f.count; ++e) {
            const double* blk = &m_rot[144 * e];
            const std::int32_t* loc = &m_local[4 * e];
            double u[12];
            for (int b = 0; b < 4; ++b)
                for (int j = 0; j < 3; ++j) u[3 * b + j] = loc[b] >= 0 ? x[3 * static_cast<std::size_t>(loc[b]) + static_cast<std::size_t>(j)] : 0.0;
            for (int a = 0; a < 4; ++a) {
                if (loc[a] < 0) continue;
                for (int i = 0; i < 3; ++i) {
                    double sum = 0;
                    for (int q = 0; q < 12; ++q) sum += blk[12 * (3 * a + i) + q] * u[q];
                    y[3 * static_cast<std::size_t>(loc[a]) + static_cast<std::size_t>(i)] += sum;
                }
            }
        }
    };
    // Block-Jacobi preconditioner: the inverse of each node's 3×3 diagonal block.
    std::fill(m_prec.begin(), m_prec.end(), 0.0);
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a) m_prec[9 * i + static_cast<std::size_t>(4 * a)] = m_mass[i];
    for (std::size_t e = 0; e < f.count; ++e) {
        const double* blk = &m_rot[144 * e];
        for (int a = 0; a < 4; ++a) {
            const std::int32_t la = m_local[4 * e + static_cast<std::size_t>(a)];
            if (la < 0) continue;
            for (int i = 0; i < 3; ++i)
                for (int j = 0; j < 3; ++j) m_prec[9 * static_cast<std::size_t>(la) + static_cast<std::size_t>(3 * i + j)] += blk[12 * (3 * a + i) + 3 * a + j];
        }
    }
    for (std::size_t i = 0; i < nl; ++i) {
        double* m = &m_prec[9 * i];
        const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
        const double inv[9] = {(m[4] * m[8] - m[5] * m[7]) / det, (m[2] * m[7] - m[1] * m[8]) / det, (m[1] * m[5] - m[2] * m[4]) / det,
                               (m[5] * m[6] - m[3] * m[8]) / det, (m[0] * m[8] - m[2] * m[6]) / det, (m[2] * m[3] - m[0] * m[5]) / det,
                               (m[3] * m[7] - m[4] * m[6]) / det, (m[1] * m[6] - m[0] * m[7]) / det, (m[0] * m[4] - m[1] * m[3]) / det};
        std::copy(inv, inv + 9, m);
    }
    auto precondition = [&](const std::vector<double>& r, std::vector<double>& z) {
        for (std::size_t i = 0; i < nl; ++i) {
            const double* m = &m_prec[9 * i];
            const double* ri = &r[3 * i];
            for (int a = 0; a < 3; ++a) z[3 * i + static_cast<std::size_t>(a)] = m[3 * a] * ri[0] + m[3 * a + 1] * ri[1] + m[3 * a + 2] * ri[2];
        }
    };
    auto dot = [&](const std::vector<double>& a, const std::vector<double>& b) {
        double sum = 0;
        for (std::size_t i = 0; i < n3; ++i) sum += a[i] * b[i];
        return sum;
    };

    // Warm start from v*.
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a) m_sol[3 * i + static_cast<std::size_t>(a)] = s.v[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)];
    apply(m_sol, m_q);
    for (std::size_t i = 0; i < n3; ++i) m_r[i] = m_rhs[i] - m_q[i];
    precondition(m_r, m_z);
    m_p = m_z;
    double rz = dot(m_r, m_z);
    // Stop on the preconditioned residual relative to that of b (M-weighted for a diagonal M).
    std::vector<double>& zb = m_q;
    precondition(m_rhs, zb);
    const double bnorm = std::sqrt(std::max(dot(m_rhs, zb), 0.0));
    const double stop = m_settings.cg_tolerance * bnorm;
    iterations = 0;
    while (std::sqrt(std::max(rz, 0.0)) > stop) {
        if (iterations >= m_settings.cg_max_iterations) return false;
        apply(m_p, m_q);
        const double pq = dot(m_p, m_q);
        if (!(pq > 0)) return false;
        const double alpha = rz / pq;
        for (std::size_t i = 0; i < n3; ++i) {
            m_sol[i] += alpha * m_p[i];
            m_r[i] -= alpha * m_q[i];
        }
        precondition(m_r, m_z);
        const double rz_new = dot(m_r, m_z);
        const double beta = rz_new / rz;
        rz = rz_new;
        for (std::size_t i = 0; i < n3; ++i) m_p[i] = m_z[i] + beta * m_p[i];
        ++iterations;
    }
    return true;
}

}  // namespace stab::runtime::detail
