// SPDX-License-Identifier: MIT
#include "stab/bake/spectrum.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include <utility>
#include <vector>

#include <Spectra/SymEigsSolver.h>

#include "stab/config.hpp"
#include "stab/core/error.hpp"

#if STAB_WITH_TBB
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#endif

namespace stab::bake {

ScaledStiffness::ScaledStiffness(std::span<const std::int32_t> tets, std::span<const double> node_mass,
                                 std::span<const std::uint8_t> fixed,
                                 const std::function<element::Mat12(std::size_t)>& element_matrix)
    : m_tets(tets.begin(), tets.end()) {
    const std::size_t n = node_mass.size();
    if (tets.size() % 4 != 0)
        throw Exception("ScaledStiffness: tets is not a multiple of 4");
    if (!fixed.empty() && fixed.size() != n)
        throw Exception("ScaledStiffness: the fixed mask has the wrong size");
    m_dof.assign(n, -1);
    std::int64_t free = 0;
    for (std::size_t i = 0; i < n; ++i)
        if (fixed.empty() || !fixed[i])
            m_dof[i] = free++;
    if (free == 0)
        throw Exception("global lambda_max: every node is fixed");
    if (3 * free > std::numeric_limits<int>::max())
        throw Exception("global lambda_max: too many nodes for 32-bit indices");
    m_inv_sqrt_mass.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        if (!(node_mass[i] > 0))
            throw Exception("global lambda_max: node " + std::to_string(i) + " has no mass");
        m_inv_sqrt_mass[i] = 1.0 / std::sqrt(node_mass[i]);
    }
    for (std::int32_t v : m_tets)
        if (v < 0 || static_cast<std::size_t>(v) >= n)
            throw Exception("ScaledStiffness: node index out of range");

    // The block pattern: each free node's free neighbours (itself included), sorted.
    const std::size_t nt = m_tets.size() / 4;
    const auto nf = static_cast<std::size_t>(free);
    m_block_start.assign(nf + 1, 0);
    {
        std::vector<std::pair<std::int32_t, std::int32_t>> pairs;  // (row node, column node), free DOF / 3
        pairs.reserve(nt * 16);
        for (std::size_t e = 0; e < nt; ++e)
            for (int a = 0; a < 4; ++a) {
                const std::int64_t da =
                    m_dof[static_cast<std::size_t>(m_tets[4 * e + static_cast<std::size_t>(a)])];
                if (da < 0)
                    continue;
                for (int b = 0; b < 4; ++b) {
                    const std::int64_t db =
                        m_dof[static_cast<std::size_t>(m_tets[4 * e + static_cast<std::size_t>(b)])];
                    if (db >= 0)
                        pairs.emplace_back(static_cast<std::int32_t>(da), static_cast<std::int32_t>(db));
                }
            }
        std::sort(pairs.begin(), pairs.end());
        pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
        m_block_col.resize(pairs.size());
        for (std::size_t k = 0; k < pairs.size(); ++k) {
            ++m_block_start[static_cast<std::size_t>(pairs[k].first) + 1];
            m_block_col[k] = pairs[k].second;
        }
        for (std::size_t r = 0; r < nf; ++r)
            m_block_start[r + 1] += m_block_start[r];
    }
    m_values.assign(9 * m_block_col.size(), 0.0);
    // Each element's blocks added in element order, as an assembly from triplets would sum them.
    for (std::size_t e = 0; e < nt; ++e) {
        const element::Mat12 k = element_matrix(e);
        for (int a = 0; a < 4; ++a) {
            const auto na = static_cast<std::size_t>(m_tets[4 * e + static_cast<std::size_t>(a)]);
            const std::int64_t da = m_dof[na];
            if (da < 0)
                continue;
            const auto row_begin = m_block_col.begin() + m_block_start[static_cast<std::size_t>(da)];
            const auto row_end = m_block_col.begin() + m_block_start[static_cast<std::size_t>(da) + 1];
            for (int b = 0; b < 4; ++b) {
                const auto nb = static_cast<std::size_t>(m_tets[4 * e + static_cast<std::size_t>(b)]);
                const std::int64_t db = m_dof[nb];
                if (db < 0)
                    continue;
                const auto block = static_cast<std::size_t>(
                    std::lower_bound(row_begin, row_end, static_cast<std::int32_t>(db)) -
                    m_block_col.begin());
                const double s = m_inv_sqrt_mass[na] * m_inv_sqrt_mass[nb];
                double* v = &m_values[9 * block];
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j)
                        v[3 * i + j] += s * k(3 * a + i, 3 * b + j);
            }
        }
    }
}

void ScaledStiffness::set_corrections(std::vector<std::int32_t> elements,
                                      std::vector<element::Mat12> matrices) {
    if (elements.size() != matrices.size())
        throw Exception("ScaledStiffness: one correction per element");
    for (std::int32_t e : elements)
        if (e < 0 || static_cast<std::size_t>(e) >= m_tets.size() / 4)
            throw Exception("ScaledStiffness: element out of range");
    m_elements = std::move(elements);
    m_matrices = std::move(matrices);
    m_active = 0;
}

void ScaledStiffness::set_active(std::size_t k) {
    if (k > m_elements.size())
        throw Exception("ScaledStiffness: more active corrections than there are");
    m_active = k;
}

void ScaledStiffness::set_mass_scale(std::vector<double> scale) {
    if (scale.empty()) {
        m_scale.resize(0);
        return;
    }
    if (scale.size() != m_dof.size())
        throw Exception("ScaledStiffness: one mass scale per node");
    m_scale.resize(size());
    for (std::size_t i = 0; i < scale.size(); ++i) {
        if (!(scale[i] > 0 && scale[i] <= 1))
            throw Exception("ScaledStiffness: mass scale of node " + std::to_string(i) + " outside (0, 1]");
        if (m_dof[i] >= 0)
            for (int k = 0; k < 3; ++k)
                m_scale(3 * m_dof[i] + k) = scale[i];
    }
}

void ScaledStiffness::apply(const double* x_in, double* y) const {
    const double* x = x_in;
    if (m_scale.size() > 0) {  // S A S x
        m_scaled_x = m_scale.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(x_in, size()));
        x = m_scaled_x.data();
    }
    const Eigen::Index n = size();
    Eigen::Map<Eigen::VectorXd> yv(y, n);
    // Three rows (one node) at a time: each block's column DOFs are read once for its 9 entries.
    // Each row's sum still runs over its columns in increasing order, one addition at a time,
    // so the product is that of the scalar compressed rows to the bit.
    auto rows = [&](std::size_t begin, std::size_t end) {
        for (std::size_t d = begin; d < end; ++d) {
            double s0 = 0, s1 = 0, s2 = 0;
            const auto kend = static_cast<std::size_t>(m_block_start[d + 1]);
            for (auto k = static_cast<std::size_t>(m_block_start[d]); k < kend; ++k) {
                const double* v = &m_values[9 * k];
                const double* xc = x + 3 * static_cast<std::size_t>(m_block_col[k]);
                const double x0 = xc[0], x1 = xc[1], x2 = xc[2];
                s0 += v[0] * x0;
                s0 += v[1] * x1;
                s0 += v[2] * x2;
                s1 += v[3] * x0;
                s1 += v[4] * x1;
                s1 += v[5] * x2;
                s2 += v[6] * x0;
                s2 += v[7] * x1;
                s2 += v[8] * x2;
            }
            y[3 * d] = s0;
            y[3 * d + 1] = s1;
            y[3 * d + 2] = s2;
        }
    };
    const std::size_t nodes = m_block_start.size() - 1;
#if STAB_WITH_TBB
    if (m_threads != 1 && nodes >= 10000) {
        tbb::task_arena arena(m_threads > 0 ? m_threads : tbb::task_arena::automatic);
        arena.execute([&] {
            tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nodes, 1024),
                              [&](const tbb::blocked_range<std::size_t>& r) { rows(r.begin(), r.end()); });
        });
    } else {
        rows(0, nodes);
    }
#else
    rows(0, nodes);
#endif
    for (std::size_t c = 0; c < m_active; ++c) {
        const auto e = static_cast<std::size_t>(m_elements[c]);
        element::Vec12 u = element::Vec12::Zero();
        std::int64_t dof[4];
        double s[4];
        for (int a = 0; a < 4; ++a) {
            const auto node = static_cast<std::size_t>(m_tets[4 * e + static_cast<std::size_t>(a)]);
            dof[a] = m_dof[node];
            s[a] = m_inv_sqrt_mass[node];
            if (dof[a] >= 0)
                for (int i = 0; i < 3; ++i)
                    u(3 * a + i) = s[a] * x[3 * dof[a] + i];
        }
        const element::Vec12 w = m_matrices[c] * u;
        for (int a = 0; a < 4; ++a)
            if (dof[a] >= 0)
                for (int i = 0; i < 3; ++i)
                    y[3 * dof[a] + i] += s[a] * w(3 * a + i);
    }
    if (m_scale.size() > 0)
        yv.array() *= m_scale.array();
}

Eigen::MatrixXd ScaledStiffness::dense() const {
    const Eigen::Index n = size();
    Eigen::MatrixXd a(n, n);
    Eigen::VectorXd unit = Eigen::VectorXd::Zero(n);
    for (Eigen::Index j = 0; j < n; ++j) {
        unit(j) = 1;
        apply(unit.data(), a.col(j).data());
        unit(j) = 0;
    }
    return 0.5 * (a + a.transpose());
}

namespace {

/// The matrix product Spectra calls (its OpType concept).
class Product {
public:
    using Scalar = double;
    explicit Product(const ScaledStiffness& a) : m_a(a) {}
    Eigen::Index rows() const { return m_a.size(); }
    Eigen::Index cols() const { return m_a.size(); }
    void perform_op(const double* in, double* out) const { m_a.apply(in, out); }

private:
    const ScaledStiffness& m_a;
};

double dense_lambda_max(const ScaledStiffness& a, Eigen::VectorXd* vector) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(a.dense());
    if (es.info() != Eigen::Success)
        throw Exception("global lambda_max: the dense eigensolver failed");
    const Eigen::Index top = es.eigenvalues().size() - 1;
    if (vector)
        *vector = es.eigenvectors().col(top);
    return es.eigenvalues()(top);
}

}  // namespace

LambdaMax lambda_max(const ScaledStiffness& a, const LanczosSettings& s, Eigen::VectorXd* vector) {
    LambdaMax r;
    r.free_dofs = static_cast<std::size_t>(a.size());
    if (a.size() < 3) {
        r.lambda_max = dense_lambda_max(a, vector);
        return r;
    }
    Product prod(a);
    const Eigen::Index ncv = std::min<Eigen::Index>(std::max(s.subspace, 3), a.size());
    Spectra::SymEigsSolver<Product> eigs(prod, 1, ncv);
    if (vector && vector->size() == a.size() && vector->norm() > 0) {
        // Warm start: the last Ritz vector plus a little deterministic noise, so that a direction
        // the previous operator lacked is still present.
        Eigen::VectorXd start = vector->normalized();
        std::mt19937_64 rng(12345);
        std::uniform_real_distribution<double> unit(-1.0, 1.0);
        const double scale = 1e-3 / std::sqrt(static_cast<double>(a.size()));
        for (Eigen::Index i = 0; i < start.size(); ++i)
            start(i) += scale * unit(rng);
        eigs.init(start.data());
    } else {
        eigs.init();
    }
    const Eigen::Index found = eigs.compute(Spectra::SortRule::LargestAlge, s.max_restarts, s.tolerance);
    r.restarts = static_cast<int>(eigs.num_iterations());
    r.converged = eigs.info() == Spectra::CompInfo::Successful;
    if (found < 1 || !r.converged) {
        // Spectra returns no value when it did not converge; fall back to the dense solver where
        // that is affordable.
        if (a.size() > 6000)
            throw Exception("global lambda_max: Lanczos did not converge in " +
                            std::to_string(s.max_restarts) +
                            " restarts (raise LanczosSettings::max_restarts or subspace)");
        r.lambda_max = dense_lambda_max(a, vector);
        return r;
    }
    r.lambda_max = eigs.eigenvalues()(0);
    if (vector)
        *vector = eigs.eigenvectors().col(0);
    return r;
}

}  // namespace stab::bake
