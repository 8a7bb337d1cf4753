// SPDX-License-Identifier: MIT
#include "implicit.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>

#include "stab/config.hpp"

#if STAB_WITH_CHOLMOD
#include "cholmod_workspace.hpp"
#endif

#include "forces.hpp"
#include "implicit_capacitance.hpp"

namespace stab::runtime::detail {

#if STAB_WITH_CHOLMOD
struct ImplicitRemovedStiffness::Cholmod : CholmodWorkspace {};
#else
struct ImplicitRemovedStiffness::Cholmod {};  // never made: a build without CHOLMOD solves by CG
constexpr const char* no_cholmod =
    "implicit treatment: the solver cholmod needs CHOLMOD, and this runtime was built without it "
    "(STAB_WITH_CHOLMOD=OFF): use cg or automatic";
#endif

struct ImplicitRemovedStiffness::RestFrame {
    Eigen::SimplicialLLT<Eigen::SparseMatrix<double>> llt;
    double dt = -1;  // the Δt of the factor; -1: none
    bool ok = false;
    mutable Eigen::VectorXd t;
};

ImplicitRemovedStiffness::~ImplicitRemovedStiffness() = default;

std::unique_ptr<ImplicitRemovedStiffness> ImplicitRemovedStiffness::create(
    const FilteredElements& filtered, std::vector<double> removed, std::span<const double> mass,
    std::span<const double> inv_mass, const ImplicitSettings& settings, double stability_radius,
    std::string& error) {
#if !STAB_WITH_CHOLMOD
    if (settings.solver == ImplicitSolver::cholmod) {
        error = no_cholmod;
        return nullptr;
    }
#endif
    std::unique_ptr<ImplicitRemovedStiffness> t(new ImplicitRemovedStiffness());
    const std::size_t ne = filtered.count;
    if (removed.size() != 144 * ne) {
        error = "implicit treatment: 144 removed-stiffness values per filtered element expected";
        return nullptr;
    }
    t->m_settings = settings;
    const double c = stability_radius;
    if (settings.scheme == ImplicitScheme::automatic)
        t->m_settings.scheme = c * c >= 2 ? ImplicitScheme::damped : ImplicitScheme::trapezoidal;
    if (t->m_settings.scheme != ImplicitScheme::trapezoidal && !(c * c >= 2)) {
        error =
            "implicit treatment: the midpoint, damped and backward schemes need a stability radius c >= "
            "sqrt(2) (c "
            "= " +
            std::to_string(c) + " with this damping and dt); use the trapezoidal scheme";
        return nullptr;
    }
    t->m_sigma = t->m_settings.scheme == ImplicitScheme::trapezoidal ? 1.0 / (c * c)
                 : t->m_settings.scheme == ImplicitScheme::midpoint  ? 0.5
                                                                     : 1.0;
    t->m_theta = t->m_settings.scheme == ImplicitScheme::backward ? 0.0 : 1.0;
    if (t->m_settings.scheme == ImplicitScheme::damped) {
        const double theta = settings.retention;
        if (!(theta > 0 && theta <= 1)) {
            error = "implicit treatment: the damped scheme's retention must be in (0, 1], not " +
                    std::to_string(theta);
            return nullptr;
        }
        t->m_theta = theta;
        t->m_sigma = 1.0 / (1.0 + theta);
    }
    t->m_filtered = &filtered;
    // ΔKe = Φ(Λ − Λ')Φᵀ has the rank of the clamped eigenvalues (often 1 or 2 of 12): keep it as
    // We Weᵀ, We = Φk (Λ − Λ')k^½ (12 × k), which makes every product with the system 144/(24k)
    // times cheaper and a sixth or less of the memory traffic. Eigenvalues at or below 1e-12 of
    // the element's largest are the rounding of Ke − K'e, not removed stiffness, and are dropped.
    t->m_wofs.assign(ne + 1, 0);
    t->m_w.clear();
    t->m_w.reserve(12 * 2 * ne);
    for (std::size_t e = 0; e < ne; ++e) {
        Eigen::Matrix<double, 12, 12> d;
        for (int i = 0; i < 12; ++i)
            for (int j = 0; j < 12; ++j)
                d(i, j) = 0.5 * (removed[144 * e + static_cast<std::size_t>(12 * i + j)] +
                                 removed[144 * e + static_cast<std::size_t>(12 * j + i)]);
        const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 12, 12>> eig(d);
        if (eig.info() != Eigen::Success) {
            error = "implicit treatment: the eigen-decomposition of filtered element " + std::to_string(e) +
                    "'s removed stiffness failed";
            return nullptr;
        }
        const double top = eig.eigenvalues()(11);
        std::uint32_t k = 0;
        for (int m = 11; m >= 0; --m) {
            const double mu = eig.eigenvalues()(m);
            if (!(mu > 1e-12 * top))
                break;
            const double scale = std::sqrt(mu);
            for (int i = 0; i < 12; ++i)
                t->m_w.push_back(scale * eig.eigenvectors()(i, m));
            ++k;
        }
        t->m_wofs[e + 1] = t->m_wofs[e] + k;
    }
    t->m_u.assign(t->m_w.size(), 0.0);
    t->m_vold.assign(12 * ne, 0.0);
    t->m_prescribed.assign(12 * ne, 0.0);
    t->m_modal.assign(t->m_w.size() / 12, 0.0);
    t->m_local.assign(4 * ne, -1);

    // Local numbering of the free nodes of the filtered elements, in ascending global order;
    // with rotation groups, the free nodes of their patches too (implicit_columns.cpp).
    std::vector<std::int32_t> nodes;
    for (std::size_t i = 0; i < 4 * ne; ++i) {
        const std::int32_t n = filtered.nodes[i];
        if (inv_mass[static_cast<std::size_t>(n)] > 0)
            nodes.push_back(n);
    }
    if (filtered.group_count() > 0)
        for (const std::int32_t n : filtered.patch_node)
            if (inv_mass[static_cast<std::size_t>(n)] > 0)
                nodes.push_back(n);
    std::sort(nodes.begin(), nodes.end());
    nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
    t->m_nodes = nodes;
    for (std::size_t i = 0; i < 4 * ne; ++i) {
        const auto it = std::lower_bound(nodes.begin(), nodes.end(), filtered.nodes[i]);
        if (it != nodes.end() && *it == filtered.nodes[i])
            t->m_local[i] = static_cast<std::int32_t>(it - nodes.begin());
    }
    const std::size_t nl = nodes.size(), n3 = 3 * nl;
    t->m_mass.resize(nl);
    for (std::size_t i = 0; i < nl; ++i)
        t->m_mass[i] = mass[static_cast<std::size_t>(nodes[i])];
    t->find_light_nodes();
    for (auto* v : {&t->m_rhs, &t->m_sol, &t->m_r, &t->m_z, &t->m_p, &t->m_q, &t->m_vstar, &t->m_correction,
                    &t->m_vminus, &t->m_acc_correction, &t->m_vfree_old})
        v->assign(n3, 0.0);
    t->m_prec.assign(9 * nl, 0.0);
    if (nl == 0)
        return t;
    t->m_node_element.assign(nl, -1);
    for (std::size_t i = 0; i < 4 * ne; ++i)
        if (t->m_local[i] >= 0 && t->m_node_element[static_cast<std::size_t>(t->m_local[i])] < 0)
            t->m_node_element[static_cast<std::size_t>(t->m_local[i])] = static_cast<std::int32_t>(i / 4);
    t->setup_patch();
    if (settings.preconditioner == ImplicitPreconditioner::rest_frame)
        t->m_rest = std::make_unique<RestFrame>();
    if (settings.preconditioner == ImplicitPreconditioner::capacitance && !t->setup_capacitance(error))
        return nullptr;

    // Automatic: the conjugate gradient, measured faster than CHOLMOD's per-step refactorisation
    // on every sample (docs/accuracy.md); CHOLMOD is set up when a CG solve does not converge.
    if (settings.solver != ImplicitSolver::cholmod)
        return t;

    std::string cholmod_error;
    if (!t->setup_cholmod(cholmod_error)) {
        error = cholmod_error;
        return nullptr;
    }
    return t;
}

bool ImplicitRemovedStiffness::setup_cholmod(std::string& error) noexcept {
#if !STAB_WITH_CHOLMOD
    error = no_cholmod;  // the automatic solver stays with CG
    return false;
#else
    const std::size_t ne = m_filtered->count, n3 = 3 * m_nodes.size();
    try {
        // CHOLMOD: the upper triangle of the 3×3-block pattern of node pairs sharing an element,
        // in compressed columns with sorted rows; a slot per (element, row, column) entry.
        // Visits every upper-triangle entry (row ≤ col) of every element's free-free blocks.
        auto for_each_entry = [&](auto&& f) {
            for (std::size_t e = 0; e < ne; ++e)
                for (int a = 0; a < 4; ++a) {
                    const std::int32_t la = m_local[4 * e + static_cast<std::size_t>(a)];
                    if (la < 0)
                        continue;
                    for (int b = 0; b < 4; ++b) {
                        const std::int32_t lb = m_local[4 * e + static_cast<std::size_t>(b)];
                        if (lb < 0)
                            continue;
                        for (int i = 0; i < 3; ++i)
                            for (int j = 0; j < 3; ++j) {
                                const std::int32_t row = 3 * la + i, col = 3 * lb + j;
                                if (row <= col)
                                    f(e, static_cast<std::size_t>(12 * (3 * a + i) + 3 * b + j), col, row);
                            }
                    }
                }
        };
        // With rotation groups, every pair of free nodes of a patch (implicit_columns.cpp): the
        // visitor gets each group's dense index p·3np + q and the (col, row) of its upper entries.
        const FilteredElements& f = *m_filtered;
        auto for_each_patch_entry = [&](auto&& g) {
            for (std::size_t k = 0; m_patch && k < f.group_count(); ++k) {
                const std::uint32_t first = f.patch_offset[k], np = f.patch_offset[k + 1] - first;
                for (std::uint32_t a = 0; a < np; ++a)
                    for (std::uint32_t b = 0; b < np; ++b) {
                        const std::int32_t la = m_patch_local[first + a], lb = m_patch_local[first + b];
                        if (la < 0 || lb < 0)
                            continue;
                        for (std::int32_t i = 0; i < 3; ++i)
                            for (std::int32_t j = 0; j < 3; ++j) {
                                const std::int32_t row = 3 * la + i, col = 3 * lb + j;
                                if (row <= col)
                                    g(k,
                                      static_cast<std::size_t>((3 * a + static_cast<std::uint32_t>(i)) * 3 *
                                                                   np +
                                                               3 * b + static_cast<std::uint32_t>(j)),
                                      col, row);
                            }
                    }
            }
        };
        // The (col, row) keys of every entry, sorted and unique: each one's slot is its rank.
        std::vector<std::pair<std::int32_t, std::int32_t>> entry;
        for_each_entry([&](std::size_t, std::size_t, std::int32_t col, std::int32_t row) {
            entry.emplace_back(col, row);
        });
        for_each_patch_entry([&](std::size_t, std::size_t, std::int32_t col, std::int32_t row) {
            entry.emplace_back(col, row);
        });
        for (std::size_t i = 0; i < n3; ++i)
            entry.emplace_back(static_cast<std::int32_t>(i), static_cast<std::int32_t>(i));
        std::sort(entry.begin(), entry.end());
        entry.erase(std::unique(entry.begin(), entry.end()), entry.end());
        auto slot_of = [&](std::int32_t col, std::int32_t row) {
            return static_cast<std::int32_t>(
                std::lower_bound(entry.begin(), entry.end(), std::pair{col, row}) - entry.begin());
        };
        m_slot.assign(144 * ne, -1);
        for_each_entry([&](std::size_t e, std::size_t q, std::int32_t col, std::int32_t row) {
            m_slot[144 * e + q] = slot_of(col, row);
        });
        m_patch_slot_ofs.assign(f.group_count() + 1, 0);
        for (std::size_t k = 0; m_patch && k < f.group_count(); ++k) {
            const std::size_t np = f.patch_offset[k + 1] - f.patch_offset[k];
            m_patch_slot_ofs[k + 1] = m_patch_slot_ofs[k] + 9 * np * np;
        }
        m_patch_slot.assign(m_patch_slot_ofs.back(), -1);
        for_each_patch_entry([&](std::size_t k, std::size_t q, std::int32_t col, std::int32_t row) {
            m_patch_slot[m_patch_slot_ofs[k] + q] = slot_of(col, row);
        });
        m_diag_slot.resize(n3);
        for (std::size_t i = 0; i < n3; ++i)
            m_diag_slot[i] = slot_of(static_cast<std::int32_t>(i), static_cast<std::int32_t>(i));

        m_cholmod = std::make_unique<Cholmod>();
        Cholmod& ch = *m_cholmod;
        ch.c.supernodal = CHOLMOD_AUTO;
        ch.c.nmethods = 1;
        ch.c.method[0].ordering = CHOLMOD_AMD;
        ch.a = cholmod_allocate_sparse(n3, n3, entry.size(), 1, 1, 1, CHOLMOD_REAL, &ch.c);
        ch.b = cholmod_zeros(n3, 1, CHOLMOD_REAL, &ch.c);
        if (!ch.a || !ch.b) {
            error = "implicit treatment: CHOLMOD could not allocate the matrix";
            return false;
        }
        auto* colp = static_cast<int*>(ch.a->p);
        auto* rowi = static_cast<int*>(ch.a->i);
        std::fill_n(colp, n3 + 1, 0);
        std::size_t k = 0;
        for (const auto& [col, row] : entry) {
            ++colp[static_cast<std::size_t>(col) + 1];
            rowi[k++] = row;
        }
        for (std::size_t col = 0; col < n3; ++col)
            colp[col + 1] += colp[col];
        std::fill_n(static_cast<double*>(ch.a->x), entry.size(), 1.0);
        ch.l = cholmod_analyze(ch.a, &ch.c);
        if (!ch.l || ch.c.status < CHOLMOD_OK) {
            error = "implicit treatment: CHOLMOD's analysis failed";
            return false;
        }
    } catch (const std::bad_alloc&) {
        error = "implicit treatment: out of memory setting up CHOLMOD";
        m_cholmod.reset();
        return false;
    }
    return true;
#endif
}

void ImplicitRemovedStiffness::before_kick(StepState& s) noexcept {
    m_folded_current = false;        // a new force pass: new rotations and levers
    if (m_theta == 0 || m_have_old)  // the backward scheme keeps nothing of the last step
        return;
    m_have_old = true;
    const FilteredElements& f = *s.filtered;
    for (std::size_t i = 0; i < 4 * f.count; ++i)
        for (int a = 0; a < 3; ++a)
            m_vold[3 * i + static_cast<std::size_t>(a)] =
                s.v[3 * static_cast<std::size_t>(f.nodes[i]) + static_cast<std::size_t>(a)];
    for (std::size_t i = 0; i < m_nodes.size(); ++i)
        for (std::size_t a = 0; a < 3; ++a)
            m_vfree_old[3 * i + a] = s.v[3 * static_cast<std::size_t>(m_nodes[i]) + a];
}

void ImplicitRemovedStiffness::rotated_modes(const StepState& s) noexcept {
    const FilteredElements& f = *s.filtered;
    const double h = std::sqrt(m_sigma) * s.dt;
    for (std::size_t e = 0; e < f.count; ++e) {
        const double* r = &f.rotation[9 * e];  // row-major
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
            const double* w = &m_w[12 * m];
            double* u = &m_u[12 * m];
            for (int a = 0; a < 4; ++a)
                for (int i = 0; i < 3; ++i)
                    u[3 * a + i] =
                        h * (r[3 * i] * w[3 * a] + r[3 * i + 1] * w[3 * a + 1] + r[3 * i + 2] * w[3 * a + 2]);
        }
    }
    if (m_patch)
        patch_levers(s);
    if (m_folded)
        fold_levers(s);
    m_folded_current = m_folded;
    m_folded_dt = s.dt;
}

double ImplicitRemovedStiffness::added_kinetic_energy(std::span<const double> v, double dt,
                                                      bool after_step) const noexcept {
    if (after_step && m_folded_current && dt == m_folded_dt) {
        // The velocity solve's folded columns, √σΔt (Re We + levers) at every corner, fixed ones
        // included: ¼ (1 + θ) Σ (Ueᵀ ve)², the sum below without redoing the levers.
        const FilteredElements& f = *m_filtered;
        double sum = 0;
        for (std::size_t e = 0; e < f.count; ++e) {
            const std::int32_t* nd = &f.nodes[4 * e];
            for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                const double* u = &m_uf[12 * m];
                double t = 0;
                for (std::size_t c = 0; c < 4; ++c) {
                    const double* vc = &v[3 * static_cast<std::size_t>(nd[c])];
                    t += u[3 * c] * vc[0] + u[3 * c + 1] * vc[1] + u[3 * c + 2] * vc[2];
                }
                sum += t * t;
            }
        }
        return 0.25 * (1 + m_theta) * sum;
    }
    if (m_patch)
        return 0.25 * m_sigma * (1 + m_theta) * dt * dt * patch_added_energy(v);
    // ½ σΔt² Σe |Weᵀ Reᵀ ve|², with the rotations of the last force pass (every corner's
    // velocity: a moving support's too).
    const FilteredElements& f = *m_filtered;
    double sum = 0;
    for (std::size_t e = 0; e < f.count; ++e) {
        const double* r = &f.rotation[9 * e];  // row-major
        double local[12];                      // Reᵀ ve
        for (int a = 0; a < 4; ++a) {
            const double* va = &v[3 * static_cast<std::size_t>(f.nodes[4 * e + static_cast<std::size_t>(a)])];
            for (int i = 0; i < 3; ++i)
                local[3 * a + i] = r[i] * va[0] + r[3 + i] * va[1] + r[6 + i] * va[2];
        }
        for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
            const double* w = &m_w[12 * m];
            double t = 0;
            for (int q = 0; q < 12; ++q)
                t += w[q] * local[q];
            sum += t * t;
        }
    }
    return 0.25 * m_sigma * (1 + m_theta) * dt * dt * sum;
}

void ImplicitRemovedStiffness::after_kick(StepState& s, ProjectionReport& rep) noexcept {
    const std::size_t nl = m_nodes.size();
    if (nl == 0)
        return;
    rotated_modes(s);
    const FilteredElements& f = *s.filtered;

    // The unknown is the increment δ = v⁺ − θv₋ on the free nodes (θ = 0 for the backward
    // scheme, 1 for midpoint and trapezoidal, the retention for the damped one):
    // (M + B) δ = M (v* − θv₋) − B_·p (v⁺_p − θv₋_p), B = σΔt²ΔK_rot, fixed nodes keeping their
    // prescribed v⁺_p. Solving for v⁺ itself would put B θv₋ in the right-hand side, which for a
    // stiff removed mode (σΔt²μ/m up to 10¹¹ for a 10⁻¹² sliver) dwarfs M v* and makes any
    // relative stopping rule meaningless for the soft part of v⁺.
    const bool keeps_last = m_theta > 0;  // every scheme but backward
    if (keeps_last)
        for (std::size_t q = 0; q < m_vminus.size(); ++q)
            m_vminus[q] = m_theta * m_vfree_old[q];
    else
        std::fill(m_vminus.begin(), m_vminus.end(), 0.0);
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a) {
            const std::size_t q = 3 * i + static_cast<std::size_t>(a);
            m_vstar[q] = s.v[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)];
            m_rhs[q] = m_mass[i] * (m_vstar[q] - m_vminus[q]);
        }
    // Prescribed corners: −B_·p (v⁺_p − θv₋_p), column by column (with rotation groups a
    // column reaches its whole patch).
    bool any_prescribed = false;
    for (std::size_t e = 0; e < f.count; ++e)
        for (std::size_t b = 0; b < 4; ++b) {
            const bool prescribed = m_local[4 * e + b] < 0;
            const auto nb = static_cast<std::size_t>(f.nodes[4 * e + b]);
            for (std::size_t j = 0; j < 3; ++j) {
                const double value =
                    prescribed ? (keeps_last ? m_theta * m_vold[12 * e + 3 * b + j] : 0.0) - s.v[3 * nb + j]
                               : 0.0;
                m_prescribed[12 * e + 3 * b + j] = value;
                any_prescribed = any_prescribed || value != 0;
            }
        }
    if (any_prescribed) {
        column_dots(nullptr, m_prescribed.data(), m_modal.data());
        column_scatter(m_modal.data(), m_rhs.data());
    }

    const bool ok = solve(s, rep, true);
    m_factor_current = false;
    if (!ok) {
        rep.failed = m_cholmod != nullptr;
        rep.converged = false;
        if (m_cholmod) {  // v keeps v*: the health checks see what follows
            m_have_old = false;
            return;
        }
    }
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a) {
            const std::size_t q = 3 * i + static_cast<std::size_t>(a);
            s.v[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)] =
                m_vminus[q] + m_sol[q];
        }
    if (keeps_last) {
        for (std::size_t i = 0; i < 4 * f.count; ++i)
            for (int a = 0; a < 3; ++a)
                m_vold[3 * i + static_cast<std::size_t>(a)] =
                    s.v[3 * static_cast<std::size_t>(f.nodes[i]) + static_cast<std::size_t>(a)];
        for (std::size_t i = 0; i < nl; ++i)
            for (std::size_t a = 0; a < 3; ++a)
                m_vfree_old[3 * i + a] = s.v[3 * static_cast<std::size_t>(m_nodes[i]) + a];
    }
}

bool ImplicitRemovedStiffness::solve(StepState& s, ProjectionReport& rep, bool velocity) noexcept {
    bool ok;
    int iterations = 1;
    if (m_cholmod) {
        if (!m_factor_current)
            ++rep.factorizations;
        ok = solve_cholmod(s);
    } else {
        ok = solve_cg(s, iterations, velocity);
        // Automatic: a CG that does not converge (the removed modes too stiff for the block-
        // Jacobi preconditioner, e.g. σΔt²μ/m ~ 10¹¹ for a 10⁻¹² sliver) leaves the soft part of
        // v⁺ wrong; the direct solve takes over for this step and the following ones.
        std::string error;
        if (!ok && m_settings.solver == ImplicitSolver::automatic && setup_cholmod(error)) {
            m_factor_current = false;
            ok = solve_cholmod(s);
            ++rep.factorizations;
            ++m_fallbacks;
        }
    }
    rep.iterations += iterations;
    return ok;
}

bool ImplicitRemovedStiffness::solve_added_mass(StepState& s, std::span<double> acc,
                                                ProjectionReport& rep) noexcept {
    const std::size_t nl = m_nodes.size();
    if (nl == 0)
        return true;
    rotated_modes(s);
    m_folded_current = false;  // a stage's columns, not those of the state the step ends in
    m_factor_current = false;
    std::fill(m_vminus.begin(), m_vminus.end(), 0.0);
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a) {
            const std::size_t q = 3 * i + static_cast<std::size_t>(a);
            m_vstar[q] = acc[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)];
            m_rhs[q] = m_mass[i] * m_vstar[q];
        }
    if (!solve(s, rep, false))
        return false;
    if (m_cholmod)
        m_factor_current = true;  // the velocity solve of this force pass reuses it
    for (std::size_t i = 0; i < nl; ++i)
        for (int a = 0; a < 3; ++a) {
            const std::size_t q = 3 * i + static_cast<std::size_t>(a);
            acc[3 * static_cast<std::size_t>(m_nodes[i]) + static_cast<std::size_t>(a)] = m_sol[q];
        }
    return true;
}

bool ImplicitRemovedStiffness::solve_cholmod(StepState& s) noexcept {
#if !STAB_WITH_CHOLMOD
    (void)s;
    return false;
#else
    Cholmod& ch = *m_cholmod;
    const FilteredElements& f = *s.filtered;
    if (!m_factor_current) {  // the rotations changed: assemble M + σΔt²ΔK_rot and refactorise
        auto* ax = static_cast<double*>(ch.a->x);
        std::fill_n(ax, ch.a->nzmax, 0.0);
        for (std::size_t i = 0; i < m_nodes.size(); ++i)
            for (int a = 0; a < 3; ++a)
                ax[m_diag_slot[3 * i + static_cast<std::size_t>(a)]] += m_mass[i];
        for (std::size_t k = 0; m_patch && k < f.group_count(); ++k) {
            const std::int32_t* slot = &m_patch_slot[m_patch_slot_ofs[k]];
            for (std::uint32_t j = f.group_offset[k]; j < f.group_offset[k + 1]; ++j) {
                const auto e = static_cast<std::size_t>(f.group_member[j]);
                for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                    patch_column(k, e, m, m_column);
                    // The patch and the local numbering both ascend with the global node, so the
                    // upper triangle is q ≥ p.
                    const std::size_t n = m_column.size();
                    for (std::size_t p = 0; p < n; ++p) {
                        const double cp = m_column[p];
                        const std::int32_t* row = slot + n * p;
                        for (std::size_t q = p; q < n; ++q)
                            if (row[q] >= 0)
                                ax[row[q]] += cp * m_column[q];
                    }
                }
            }
        }
        for (std::size_t e = 0; !m_patch && e < f.count; ++e) {
            const std::int32_t* slot = &m_slot[144 * e];
            for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m) {
                const double* u = &m_u[12 * m];
                for (int p = 0; p < 12; ++p)
                    for (int q = 0; q < 12; ++q)
                        if (slot[12 * p + q] >= 0)
                            ax[slot[12 * p + q]] += u[p] * u[q];
            }
        }
        if (!cholmod_factorize(ch.a, ch.l, &ch.c) || ch.c.status == CHOLMOD_NOT_POSDEF)
            return false;
    }
    std::copy(m_rhs.begin(), m_rhs.end(), static_cast<double*>(ch.b->x));
    if (!cholmod_solve2(CHOLMOD_A, ch.l, ch.b, nullptr, &ch.x, nullptr, &ch.y, &ch.e, &ch.c))
        return false;
    const auto* xs = static_cast<const double*>(ch.x->x);
    for (std::size_t i = 0; i < m_sol.size(); ++i) {
        if (!std::isfinite(xs[i]))
            return false;
        m_sol[i] = xs[i];
    }
    return true;
#endif
}

bool ImplicitRemovedStiffness::factor_rest_frame(double dt) noexcept {
    RestFrame& rf = *m_rest;
    if (rf.dt == dt)
        return rf.ok;
    rf.dt = dt;
    rf.ok = false;
    const std::size_t nl = m_nodes.size(), n3 = 3 * nl;
    const double h2 = m_sigma * dt * dt;
    try {
        std::vector<Eigen::Triplet<double>> entries;
        entries.reserve(n3 + 144 * m_filtered->count);
        for (std::size_t i = 0; i < nl; ++i)
            for (int a = 0; a < 3; ++a)
                entries.emplace_back(static_cast<int>(3 * i) + a, static_cast<int>(3 * i) + a, m_mass[i]);
        for (std::size_t e = 0; e < m_filtered->count; ++e)
            for (int p = 0; p < 12; ++p) {
                const std::int32_t lp = m_local[4 * e + static_cast<std::size_t>(p / 3)];
                if (lp < 0)
                    continue;
                for (int q = 0; q < 12; ++q) {
                    const std::int32_t lq = m_local[4 * e + static_cast<std::size_t>(q / 3)];
                    if (lq < 0)
                        continue;
                    double sum = 0;
                    for (std::uint32_t m = m_wofs[e]; m < m_wofs[e + 1]; ++m)
                        sum += m_w[12 * m + static_cast<std::size_t>(p)] *
                               m_w[12 * m + static_cast<std::size_t>(q)];
                    if (sum != 0)
                        entries.emplace_back(3 * lp + p % 3, 3 * lq + q % 3, h2 * sum);
                }
            }
        Eigen::SparseMatrix<double> a(static_cast<Eigen::Index>(n3), static_cast<Eigen::Index>(n3));
        a.setFromTriplets(entries.begin(), entries.end());
        rf.llt.compute(a);
        rf.ok = rf.llt.info() == Eigen::Success;
        rf.t.resize(static_cast<Eigen::Index>(n3));
    } catch (const std::bad_alloc&) {
        rf.ok = false;
    }
    return rf.ok;
}

void ImplicitRemovedStiffness::precondition_rest_frame(const std::vector<double>& r,
                                                       std::vector<double>& z) const noexcept {
    // z = R (M + σΔt²ΔK)⁻¹ Rᵀ r, R block-diagonal with each node's frame.
    const RestFrame& rf = *m_rest;
    const FilteredElements& f = *m_filtered;
    const std::size_t nl = m_nodes.size();
    for (std::size_t i = 0; i < nl; ++i) {
        const double* rot = &f.rotation[9 * static_cast<std::size_t>(m_node_element[i])];  // row-major
        const double* ri = &r[3 * i];
        for (int a = 0; a < 3; ++a)
            rf.t(static_cast<Eigen::Index>(3 * i) + a) =
                rot[a] * ri[0] + rot[3 + a] * ri[1] + rot[6 + a] * ri[2];
    }
    const Eigen::VectorXd y = rf.llt.solve(rf.t);
    for (std::size_t i = 0; i < nl; ++i) {
        const double* rot = &f.rotation[9 * static_cast<std::size_t>(m_node_element[i])];
        const double* yi = y.data() + 3 * i;
        for (int a = 0; a < 3; ++a)
            z[3 * i + static_cast<std::size_t>(a)] =
                rot[3 * a] * yi[0] + rot[3 * a + 1] * yi[1] + rot[3 * a + 2] * yi[2];
    }
}

}  // namespace stab::runtime::detail
