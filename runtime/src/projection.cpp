// SPDX-License-Identifier: MIT
#include "projection.hpp"

#include "forces.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include "stab/config.hpp"
#include "stab/element/element.hpp"

#if STAB_WITH_CHOLMOD
#include "cholmod_workspace.hpp"
#endif

namespace stab::runtime::detail {

#if STAB_WITH_CHOLMOD
struct FastProjection::Cholmod : CholmodWorkspace {};
#else
struct FastProjection::Cholmod {};  // never made: a build without CHOLMOD factorises densely
#endif

// Small sets: a dense LLᵀ of the whole matrix beats CHOLMOD's per-call overhead.
struct FastProjection::Dense {
    Eigen::MatrixXd a;
    Eigen::LLT<Eigen::MatrixXd, Eigen::Upper> llt;
    std::vector<int> index;  // nonzero → position in `a` (column-major, upper triangle)
    explicit Dense(std::size_t m)
        : a(Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(m), static_cast<Eigen::Index>(m))),
          llt(static_cast<Eigen::Index>(m)) {}
};

FastProjection::FastProjection() = default;
FastProjection::~FastProjection() = default;

std::string FastProjection::build(const Model& model, std::span<const double> inv_mass,
                                  const ProjectionSettings& s, const FilteredElements* filtered) {
    m_inv_mass = inv_mass;
    m_settings = s;
    m_filtered = filtered;
    const std::size_t ne = model.edge_rest.size(), nh = model.height_rest.size(),
                      nv = model.volume_rest.size();
    const std::size_t nm = model.modal_element.size();
    if (nm > 0 && (!filtered || filtered->count != model.filtered.size()))
        return "modal constraints need the filtered elements' rotations";
    const std::size_t m = ne + nh + nv + nm;
    m_kind.assign(m, 0);
    m_nodes.assign(4 * m, -1);
    m_rest.assign(m, 0);
    m_inv_scale.assign(m, 0);
    for (std::size_t k = 0; k < ne; ++k) {
        m_kind[k] = 0;
        m_nodes[4 * k] = model.edge_nodes[2 * k];
        m_nodes[4 * k + 1] = model.edge_nodes[2 * k + 1];
        m_rest[k] = model.edge_rest[k];
    }
    for (std::size_t j = 0; j < nh; ++j) {
        const std::size_t k = ne + j;
        m_kind[k] = 1;
        for (int a = 0; a < 4; ++a)
            m_nodes[4 * k + a] = model.height_nodes[4 * j + a];
        m_rest[k] = model.height_rest[j];
    }
    for (std::size_t j = 0; j < nv; ++j) {
        const std::size_t k = ne + nh + j;
        m_kind[k] = 2;
        for (int a = 0; a < 4; ++a)
            m_nodes[4 * k + a] = model.volume_nodes[4 * j + a];
        m_rest[k] = model.volume_rest[j];
    }
    m_modal_slot.assign(m, -1);
    m_phi.assign(12 * nm, 0.0);
    m_modal_filtered.assign(nm, -1);
    for (std::size_t j = 0; j < nm; ++j) {
        const std::size_t k = ne + nh + nv + j;
        const std::int32_t e = model.modal_element[j];
        const auto it = std::lower_bound(model.filtered.begin(), model.filtered.end(), e);
        if (it == model.filtered.end() || *it != e)
            return "modal constraint " + std::to_string(j) + " is on an unfiltered element";
        m_kind[k] = 3;
        m_modal_slot[k] = static_cast<std::int32_t>(j);
        m_modal_filtered[j] = static_cast<std::int32_t>(it - model.filtered.begin());
        double longest = 0;
        for (int a = 0; a < 4; ++a) {
            m_nodes[4 * k + a] = model.tets[4 * static_cast<std::size_t>(e) + static_cast<std::size_t>(a)];
            for (int b = a + 1; b < 4; ++b) {
                double d2 = 0;
                for (int c = 0; c < 3; ++c) {
                    const double d = model.rest_positions[3 * static_cast<std::size_t>(
                                                                  model.tets[4 * static_cast<std::size_t>(e) +
                                                                             static_cast<std::size_t>(b)]) +
                                                          static_cast<std::size_t>(c)] -
                                     model.rest_positions[3 * static_cast<std::size_t>(
                                                                  model.tets[4 * static_cast<std::size_t>(e) +
                                                                             static_cast<std::size_t>(a)]) +
                                                          static_cast<std::size_t>(c)];
                    d2 += d * d;
                }
                longest = std::max(longest, d2);
            }
        }
        m_rest[k] = std::sqrt(longest);
        for (int i = 0; i < 12; ++i)
            m_phi[12 * j + static_cast<std::size_t>(i)] =
                model.modal_vectors[12 * j + static_cast<std::size_t>(i)];
    }
    m_active.assign(m, 0);
    m_inactive = 0;
    for (std::size_t k = 0; k < m; ++k) {
        const double scale = std::abs(m_rest[k]);
        if (!(scale > 0) || !std::isfinite(scale))
            return "constraint " + std::to_string(k) + " has a zero or non-finite rest value";
        m_inv_scale[k] = 1.0 / scale;
        for (int a = 0; a < 4; ++a) {
            const std::int32_t n = m_nodes[4 * k + a];
            if (n >= 0 && inv_mass[static_cast<std::size_t>(n)] > 0)
                m_active[k] = 1;
        }
        if (!m_active[k])
            ++m_inactive;
    }
    m_value.assign(m, 0);
    m_lambda.assign(m, 0.0);
    m_grad.assign(12 * m, 0);

    std::vector<int> colp, rows;
    build_pattern(inv_mass.size(), colp, rows);
    return setup_factorization(colp, rows);
}

// The pattern of J M⁻¹ Jᵀ: the constraint corners at each node (CSR), the upper triangle's
// (column, row) pairs of constraints sharing a node in compressed columns, and the scatter map
// from corner pairs to the matrix's value slots.
void FastProjection::build_pattern(std::size_t nn, std::vector<int>& colp, std::vector<int>& rows) {
    const std::size_t m = m_kind.size();
    // Slots (constraint corner) per node, as CSR.
    std::vector<std::int32_t> start(nn + 1, 0);
    for (std::int32_t n : m_nodes)
        if (n >= 0)
            ++start[static_cast<std::size_t>(n) + 1];
    std::partial_sum(start.begin(), start.end(), start.begin());
    std::vector<std::int32_t> slots(static_cast<std::size_t>(start[nn]));
    {
        std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
        for (std::size_t sl = 0; sl < m_nodes.size(); ++sl)
            if (m_nodes[sl] >= 0)
                slots[static_cast<std::size_t>(fill[static_cast<std::size_t>(m_nodes[sl])]++)] =
                    static_cast<std::int32_t>(sl);
    }
    m_constrained_nodes.clear();
    struct Pair {
        std::int32_t col, row, a, b;
    };
    std::vector<Pair> pairs;
    for (std::size_t n = 0; n < nn; ++n) {
        const auto b0 = static_cast<std::size_t>(start[n]), b1 = static_cast<std::size_t>(start[n + 1]);
        if (b0 == b1)
            continue;
        m_constrained_nodes.push_back(static_cast<std::int32_t>(n));
        for (std::size_t p = b0; p < b1; ++p)
            for (std::size_t q = p; q < b1; ++q) {
                const std::int32_t kp = slots[p] / 4, kq = slots[q] / 4;
                pairs.push_back({std::max(kp, kq), std::min(kp, kq), slots[p], slots[q]});  // upper triangle
            }
    }
    m_saved.assign(3 * m_constrained_nodes.size(), 0.0);
    std::sort(pairs.begin(), pairs.end(),
              [](const Pair& u, const Pair& v) { return u.col != v.col ? u.col < v.col : u.row < v.row; });
    colp.assign(m + 1, 0);
    rows.clear();
    m_pair_a.resize(pairs.size());
    m_pair_b.resize(pairs.size());
    m_slot.resize(pairs.size());
    m_diag_slot.assign(m, -1);
    for (std::size_t i = 0; i < pairs.size(); ++i) {
        const Pair& p = pairs[i];
        if (rows.empty() || i == 0 || pairs[i - 1].col != p.col || pairs[i - 1].row != p.row) {
            rows.push_back(p.row);
            ++colp[static_cast<std::size_t>(p.col) + 1];
            if (p.row == p.col)
                m_diag_slot[static_cast<std::size_t>(p.col)] = static_cast<std::int32_t>(rows.size() - 1);
        }
        m_pair_a[i] = p.a;
        m_pair_b[i] = p.b;
        m_slot[i] = static_cast<std::int32_t>(rows.size() - 1);
    }
    std::partial_sum(colp.begin(), colp.end(), colp.begin());
}

// Dense (Eigen) or CHOLMOD, from the settings and the size; CHOLMOD's symbolic analysis once.
std::string FastProjection::setup_factorization(const std::vector<int>& colp, const std::vector<int>& rows) {
    const std::size_t m = m_kind.size();
    const ProjectionSettings& s = m_settings;
#if STAB_WITH_CHOLMOD
    const bool dense = s.factorization == Factorization::dense ||
                       (s.factorization == Factorization::automatic &&
                        m <= static_cast<std::size_t>(std::max(s.dense_limit, 0)));
#else
    // Without CHOLMOD the automatic choice is dense at any size; naming CHOLMOD is an error.
    if (s.factorization == Factorization::simplicial || s.factorization == Factorization::supernodal)
        return std::string("the factorization ") +
               (s.factorization == Factorization::simplicial ? "simplicial" : "supernodal") +
               " needs CHOLMOD, and this runtime was built without it (STAB_WITH_CHOLMOD=OFF): use dense or "
               "automatic";
    const bool dense = true;
#endif
    if (dense) {
        m_dense = std::make_unique<Dense>(m);
        m_values.assign(rows.size(), 0.0);
        m_dense->index.resize(rows.size());
        for (std::size_t col = 0; col < m; ++col)
            for (int k = colp[col]; k < colp[col + 1]; ++k)
                m_dense->index[static_cast<std::size_t>(k)] =
                    static_cast<int>(col * m) + rows[static_cast<std::size_t>(k)];
        return {};
    }
#if STAB_WITH_CHOLMOD
    m_cholmod = std::make_unique<Cholmod>();
    Cholmod& ch = *m_cholmod;
    switch (s.factorization) {
        case Factorization::automatic:
            ch.c.supernodal = CHOLMOD_AUTO;
            break;
        case Factorization::supernodal:
            ch.c.supernodal = CHOLMOD_SUPERNODAL;
            break;
        default:
            ch.c.supernodal = CHOLMOD_SIMPLICIAL;
            break;
    }
    ch.c.nmethods = 1;
    ch.c.method[0].ordering = CHOLMOD_AMD;
    ch.c.postorder = 1;
    ch.a = cholmod_allocate_sparse(m, m, rows.size(), 1, 1, 1, CHOLMOD_REAL, &ch.c);
    ch.b = cholmod_zeros(m, 1, CHOLMOD_REAL, &ch.c);
    if (!ch.a || !ch.b)
        return "CHOLMOD could not allocate the constraint matrix";
    std::copy(colp.begin(), colp.end(), static_cast<int*>(ch.a->p));
    std::copy(rows.begin(), rows.end(), static_cast<int*>(ch.a->i));
    std::fill_n(static_cast<double*>(ch.a->x), rows.size(), 1.0);
    ch.l = cholmod_analyze(ch.a, &ch.c);
    if (!ch.l || ch.c.status < CHOLMOD_OK)
        return "CHOLMOD could not analyse the constraint matrix (status " + std::to_string(ch.c.status) + ")";
    m_supernodal = ch.l->is_super != 0;
#endif
    return {};
}

bool FastProjection::factorize(const double* values) noexcept {
    if (m_dense) {
        Dense& d = *m_dense;
        for (std::size_t k = 0; k < m_values.size(); ++k)
            d.a.data()[d.index[k]] = values[k];
        d.llt.compute(d.a);
        return d.llt.info() == Eigen::Success;
    }
#if STAB_WITH_CHOLMOD
    Cholmod& ch = *m_cholmod;
    return cholmod_factorize(ch.a, ch.l, &ch.c) && ch.c.status >= CHOLMOD_OK &&
           ch.c.status != CHOLMOD_NOT_POSDEF;
#else
    return false;
#endif
}

bool FastProjection::solve() noexcept {
    const std::size_t m = m_kind.size();
    if (m_dense) {
        Eigen::Map<Eigen::VectorXd> out(m_lambda.data(), static_cast<Eigen::Index>(m));
        out = Eigen::Map<const Eigen::VectorXd>(m_value.data(), static_cast<Eigen::Index>(m));
        m_dense->llt.solveInPlace(out);
        return true;
    }
#if STAB_WITH_CHOLMOD
    Cholmod& ch = *m_cholmod;
    std::copy(m_value.begin(), m_value.end(), static_cast<double*>(ch.b->x));
    if (!cholmod_solve2(CHOLMOD_A, ch.l, ch.b, nullptr, &ch.x, nullptr, &ch.y, &ch.e, &ch.c))
        return false;
    std::copy_n(static_cast<const double*>(ch.x->x), m, m_lambda.data());
    return true;
#else
    return false;
#endif
}

double FastProjection::evaluate(std::span<const double> x, bool gradients) const noexcept {
    using element::Vec3;
    auto pos = [&](std::int32_t n) {
        const double* p = &x[3 * static_cast<std::size_t>(n)];
        return Vec3(p[0], p[1], p[2]);
    };
    double worst = 0;
    const std::size_t m = m_kind.size();
    for (std::size_t k = 0; k < m; ++k) {
        const std::int32_t* nd = &m_nodes[4 * k];
        double* g = &m_grad[12 * k];
        double c = 0;
        if (m_kind[k] == 3) {
            // C = φᵀ(Rᵀxe − x0e), ∇_a C = R φ_a, with R frozen at the last force pass.
            const auto j = static_cast<std::size_t>(m_modal_slot[k]);
            const auto f = static_cast<std::size_t>(m_modal_filtered[j]);
            const double* r = &m_filtered->rotation[9 * f];
            const double* x0 = &m_filtered->rest[12 * f];
            const double* phi = &m_phi[12 * j];
            for (int b = 0; b < 4; ++b) {
                const double* p = &x[3 * static_cast<std::size_t>(nd[b])];
                for (int a = 0; a < 3; ++a) {
                    // (Rᵀ p)_a = Σ_i R_ia p_i
                    const double local = r[a] * p[0] + r[3 + a] * p[1] + r[6 + a] * p[2];
                    c += phi[3 * b + a] * (local - x0[3 * b + a]);
                }
                if (gradients)
                    for (int i = 0; i < 3; ++i)
                        g[3 * b + i] = r[3 * i] * phi[3 * b] + r[3 * i + 1] * phi[3 * b + 1] +
                                       r[3 * i + 2] * phi[3 * b + 2];
            }
        } else if (m_kind[k] == 0) {
            Vec3 dx, dy;
            c = element::edge_constraint(pos(nd[0]), pos(nd[1]), m_rest[k], gradients ? &dx : nullptr,
                                         gradients ? &dy : nullptr);
            if (gradients)
                for (int a = 0; a < 3; ++a) {
                    g[a] = dx[a];
                    g[3 + a] = dy[a];
                }
        } else {
            std::array<Vec3, 4> gr;
            if (m_kind[k] == 1)
                c = element::height_constraint(pos(nd[0]), pos(nd[1]), pos(nd[2]), pos(nd[3]), m_rest[k],
                                               gradients ? &gr : nullptr);
            else
                c = element::volume_constraint(pos(nd[0]), pos(nd[1]), pos(nd[2]), pos(nd[3]), m_rest[k],
                                               gradients ? &gr : nullptr);
            if (gradients)
                for (int b = 0; b < 4; ++b)
                    for (int a = 0; a < 3; ++a)
                        g[3 * b + a] = gr[static_cast<std::size_t>(b)][a];
        }
        m_value[k] = c;
        if (m_active[k]) {
            const double r = std::abs(c) * m_inv_scale[k];
            worst = (r > worst || !(r == r)) ? r : worst;
        }
    }
    return worst;
}

ProjectionReport FastProjection::project(std::span<double> x) noexcept {
    ProjectionReport rep;
    if (m_chord_skip > 0)
        --m_chord_skip;
    const std::size_t m = m_kind.size();
#if STAB_WITH_CHOLMOD
    double* ax = m_dense ? m_values.data() : static_cast<double*>(m_cholmod->a->x);
#else
    double* ax = m_values.data();  // always dense
#endif
    const std::size_t nnz = m_slot.empty() ? 0 : static_cast<std::size_t>(m_slot.back()) + 1;
    double previous = std::numeric_limits<double>::infinity();
    bool chord = false;  // the last update used a factor from an earlier iterate
    const auto nodes = std::span<const std::int32_t>(m_constrained_nodes);
    for (;;) {
        double worst = evaluate(x, true);
        if (chord && !(worst <= m_settings.refactor_ratio * previous)) {
            // The reused factor did not reduce the violation enough (or, with redundant
            // constraints, amplified a direction the new J no longer annihilates): undo the
            // step and take a Newton step from the same point.
            for (std::size_t i = 0; i < nodes.size(); ++i)
                for (std::size_t a = 0; a < 3; ++a)
                    x[3 * static_cast<std::size_t>(nodes[i]) + a] = m_saved[3 * i + a];
            worst = evaluate(x, true);
            m_factored = false;
            // Back off: skip reuse for 2, 4, ... 64 projections while it keeps failing.
            m_chord_failures = std::min(m_chord_failures + 1, 6);
            m_chord_skip = 1 << m_chord_failures;
        } else if (chord) {
            m_chord_failures = 0;
        }
        chord = false;
        rep.max_violation = worst;
        if (!std::isfinite(worst)) {
            rep.failed = true;
            rep.converged = false;
            m_factored = false;
            return rep;
        }
        if (worst < m_settings.tolerance)
            return rep;
        if (rep.iterations >= m_settings.max_iterations) {
            rep.converged = false;
            return rep;
        }
        // Reuse the factor in hand (possibly from an earlier step: J M⁻¹ Jᵀ is invariant under
        // rigid motion and the constrained elements barely deform) and check the result.
        if (m_factored && m_settings.reuse_factorization && m_chord_skip == 0) {
            chord = true;
            for (std::size_t i = 0; i < nodes.size(); ++i)
                for (std::size_t a = 0; a < 3; ++a)
                    m_saved[3 * i + a] = x[3 * static_cast<std::size_t>(nodes[i]) + a];
        } else {
            // A = J M⁻¹ Jᵀ into the fixed pattern.
            std::fill_n(ax, nnz, 0.0);
            for (std::size_t i = 0; i < m_slot.size(); ++i) {
                const std::int32_t a = m_pair_a[i], b = m_pair_b[i];
                const double w = m_inv_mass[static_cast<std::size_t>(m_nodes[static_cast<std::size_t>(a)])];
                const double* ga = &m_grad[3 * static_cast<std::size_t>(a)];
                const double* gb = &m_grad[3 * static_cast<std::size_t>(b)];
                ax[m_slot[i]] += w * (ga[0] * gb[0] + ga[1] * gb[1] + ga[2] * gb[2]);
            }
            // Redundant sets are singular: shift each diagonal by `reg` of itself (a constraint
            // no free node can change gets 1: its δλ moves nothing). Retry with larger shifts.
            m_factored = false;
            double reg = m_settings.regularization, applied = 0;
            for (int attempt = 0; attempt < 3 && !m_factored; ++attempt, reg *= 1e3) {
                for (std::size_t k = 0; k < m; ++k) {
                    double& d = ax[m_diag_slot[k]];
                    d = d > 0 ? d / (1.0 + applied) * (1.0 + reg) : 1.0;
                }
                applied = reg;
                m_factored = factorize(ax);
            }
            ++rep.factorizations;
            if (!m_factored) {
                rep.failed = true;
                rep.converged = false;
                return rep;
            }
        }
        ++rep.iterations;
        previous = worst;
        if (!solve()) {
            rep.failed = true;
            rep.converged = false;
            m_factored = false;
            return rep;
        }
        // x ← x − M⁻¹ Jᵀ δλ
        const double* lam = m_lambda.data();
        for (std::size_t k = 0; k < m; ++k) {
            const int corners = m_kind[k] == 0 ? 2 : 4;
            for (int c = 0; c < corners; ++c) {
                const auto n = static_cast<std::size_t>(m_nodes[4 * k + static_cast<std::size_t>(c)]);
                const double w = m_inv_mass[n] * lam[k];
                const double* g = &m_grad[12 * k + 3 * static_cast<std::size_t>(c)];
                x[3 * n] -= w * g[0];
                x[3 * n + 1] -= w * g[1];
                x[3 * n + 2] -= w * g[2];
            }
        }
    }
}

void FastProjection::violations(std::span<const double> x, std::span<double> out) const noexcept {
    evaluate(x, false);
    for (std::size_t k = 0; k < m_kind.size(); ++k)
        out[k] = std::abs(m_value[k]) * m_inv_scale[k];
}

double FastProjection::max_violation(std::span<const double> x) const noexcept { return evaluate(x, false); }

}  // namespace stab::runtime::detail
