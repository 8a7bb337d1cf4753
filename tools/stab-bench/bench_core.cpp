// SPDX-License-Identifier: MIT
#include "bench_core.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <Spectra/SymEigsSolver.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "../common/inverted.hpp"
#include "stab/core/error.hpp"
#include "stab/element/element.hpp"
#include "stab/runtime/scene.hpp"

namespace stab::bench {

void Trajectory::push(double t, std::span<const double> positions) {
    if (nodes == 0 && x.empty())
        nodes = positions.size() / 3;
    if (positions.size() != 3 * nodes)
        throw Exception("trajectory: a sample has the wrong size");
    times.push_back(t);
    x.insert(x.end(), positions.begin(), positions.end());
}

namespace {

void check_sizes(const Trajectory& run, std::span<const double> rest, std::span<const double> mass) {
    if (rest.size() != 3 * run.nodes || mass.size() != run.nodes)
        throw Exception("bench metrics: rest positions or masses do not match the trajectory's " +
                        std::to_string(run.nodes) + " nodes");
}

void check_pair(const Trajectory& run, const Trajectory& ref) {
    if (run.nodes != ref.nodes || run.size() != ref.size() || run.size() == 0)
        throw Exception("bench metrics: the run has " + std::to_string(run.size()) + " samples of " +
                        std::to_string(run.nodes) + " nodes, the reference " + std::to_string(ref.size()) +
                        " of " + std::to_string(ref.nodes));
}

/// Σi mi |a_i − b_i|² over one sample.
double weighted_sq(std::span<const double> a, std::span<const double> b, std::span<const double> mass) {
    double s = 0;
    for (std::size_t i = 0; i < mass.size(); ++i) {
        double d2 = 0;
        for (std::size_t k = 0; k < 3; ++k) {
            const double d = a[3 * i + k] - b[3 * i + k];
            d2 += d * d;
        }
        s += mass[i] * d2;
    }
    return s;
}

double total(std::span<const double> mass) {
    double m = 0;
    for (double v : mass)
        m += v;
    return m;
}

double ratio(double num, double den, const char* what) {
    if (!(den > 0))
        throw Exception(std::string("bench metrics: the reference does not move from rest (") + what + ")");
    return std::sqrt(num / den);
}

}  // namespace

double rms_displacement(const Trajectory& run, std::span<const double> rest, std::span<const double> mass) {
    check_sizes(run, rest, mass);
    if (run.size() == 0)
        return 0;
    double s = 0;
    for (std::size_t k = 0; k < run.size(); ++k)
        s += weighted_sq(run.at(k), rest, mass);
    return std::sqrt(s / (static_cast<double>(run.size()) * total(mass)));
}

double trajectory_error(const Trajectory& run, const Trajectory& ref, std::span<const double> rest,
                        std::span<const double> mass) {
    check_pair(run, ref);
    check_sizes(ref, rest, mass);
    double num = 0, den = 0;
    for (std::size_t k = 0; k < ref.size(); ++k) {
        num += weighted_sq(run.at(k), ref.at(k), mass);
        den += weighted_sq(ref.at(k), rest, mass);
    }
    return ratio(num, den, "trajectory");
}

double final_error(const Trajectory& run, const Trajectory& ref, std::span<const double> rest,
                   std::span<const double> mass) {
    check_pair(run, ref);
    check_sizes(ref, rest, mass);
    const std::size_t k = ref.size() - 1;
    return ratio(weighted_sq(run.at(k), ref.at(k), mass), weighted_sq(ref.at(k), rest, mass), "last sample");
}

double moving_energy(std::span<const double> kinetic, std::span<const double> elastic) {
    if (elastic.size() != kinetic.size())
        throw Exception("moving_energy: the energy series differ in length");
    double scale = 0;
    for (std::size_t k = 0; k < kinetic.size(); ++k)
        scale = std::max(scale, kinetic[k] + elastic[k]);
    return scale;
}

double energy_drift(std::span<const double> kinetic, std::span<const double> elastic,
                    std::span<const double> potential, double scale) {
    const std::size_t n = kinetic.size();
    if (elastic.size() != n || potential.size() != n)
        throw Exception("energy_drift: the energy series differ in length");
    if (n == 0)
        return 0;
    if (!(scale > 0))
        scale = moving_energy(kinetic, elastic);
    const double e0 = kinetic[0] + elastic[0] + potential[0];
    double drift = 0;
    for (std::size_t k = 0; k < n; ++k)
        drift = std::max(drift, std::abs(kinetic[k] + elastic[k] + potential[k] - e0));
    return scale > 0 ? drift / scale : 0.0;
}

std::size_t inverted_count(const Trajectory& run, std::span<const std::int32_t> tets) {
    std::vector<std::uint8_t> flags(tets.size() / 4, 0);
    for (std::size_t k = 0; k < run.size(); ++k)
        tools::mark_inverted(run.at(k), tets, flags);
    return static_cast<std::size_t>(std::count(flags.begin(), flags.end(), std::uint8_t{1}));
}

// ---------------------------------------------------------------------------------------------
// Global λmax

namespace {

element::Corners corners(const cache::Model& m, std::size_t e) {
    element::Corners c;
    for (int j = 0; j < 4; ++j) {
        const auto i = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(j)]);
        c.col(j) =
            element::Vec3(m.rest_positions[3 * i], m.rest_positions[3 * i + 1], m.rest_positions[3 * i + 2]);
    }
    return c;
}

/// Element e's corner mass ρ|Ve|/4 (kg): its share of each corner's lumped mass.
double corner_mass(const cache::Model& m, std::size_t e) {
    return element::corner_mass(std::abs(element::signed_volume(corners(m, e))), m.info.material.density);
}

/// M^-1/2 K' M^-1/2 of a baked model: K'e for filtered elements, Ke from the rest shape otherwise.
/// With `mass` given (#nodes), those masses instead of the model's (all ones: K itself).
bake::ScaledStiffness operator_of(const cache::Model& m, std::span<const std::uint8_t> fixed,
                                  std::span<const double> mass = {}) {
    if (!fixed.empty() && fixed.size() != m.node_count())
        throw Exception("global_lambda_max: the fixed mask has the wrong size");
    std::vector<std::int64_t> slot(m.tet_count(), -1);
    for (std::size_t s = 0; s < m.filtered.size(); ++s)
        slot[static_cast<std::size_t>(m.filtered[s])] = static_cast<std::int64_t>(s);
    return bake::ScaledStiffness(
        m.tets, mass.empty() ? std::span<const double>(m.node_mass) : mass, fixed,
        [&](std::size_t e) -> element::Mat12 {
            if (slot[e] >= 0)
                return Eigen::Map<const Eigen::Matrix<double, 12, 12, Eigen::RowMajor>>(
                    m.filtered_stiffness.data() + 144 * static_cast<std::size_t>(slot[e]));
            return element::stiffness(corners(m, e), m.info.material);
        });
}

}  // namespace

LambdaMax global_lambda_max(const cache::Model& model, std::span<const std::uint8_t> fixed,
                            const LanczosSettings& s) {
    return bake::lambda_max(operator_of(model, fixed), s);
}

Eigen::SparseMatrix<double> selective_mass_matrix(const cache::Model& m, std::span<const std::uint8_t> fixed,
                                                  const SelectiveScaling& sms) {
    const std::size_t n = m.node_count();
    std::vector<std::int64_t> dof(n, -1);
    std::int64_t free = 0;
    for (std::size_t i = 0; i < n; ++i)
        if (fixed.empty() || !fixed[i])
            dof[i] = free++;
    std::vector<Eigen::Triplet<double>> t;
    for (std::size_t i = 0; i < n; ++i)
        if (dof[i] >= 0)
            for (int a = 0; a < 3; ++a)
                t.emplace_back(static_cast<int>(3 * dof[i] + a), static_cast<int>(3 * dof[i] + a),
                               m.node_mass[i]);
    for (std::size_t k = 0; k < sms.elements.size(); ++k) {
        const auto e = static_cast<std::size_t>(sms.elements[k]);
        const double w = sms.beta[k] * corner_mass(m, e);
        for (int p = 0; p < 4; ++p)
            for (int q = 0; q < 4; ++q) {
                const auto np = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(p)]);
                const auto nq = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(q)]);
                if (dof[np] < 0 || dof[nq] < 0)
                    continue;
                const double v = w * ((p == q ? 1.0 : 0.0) - 0.25);
                for (int a = 0; a < 3; ++a)
                    t.emplace_back(static_cast<int>(3 * dof[np] + a), static_cast<int>(3 * dof[nq] + a), v);
            }
    }
    Eigen::SparseMatrix<double> b(3 * free, 3 * free);
    b.setFromTriplets(t.begin(), t.end());
    return b;
}

namespace {

/// y = L⁻¹ K L⁻ᵀ x with M + Λ = L Lᵀ: the spectrum of (M + Λ)⁻¹K, symmetric (Spectra's OpType).
class SelectiveProduct {
public:
    using Scalar = double;
    using Cholesky =
        Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::NaturalOrdering<int>>;
    SelectiveProduct(const bake::ScaledStiffness& k, const Cholesky& llt)
        : m_k(k), m_llt(llt), m_t(k.size()), m_u(k.size()) {}
    Eigen::Index rows() const { return m_k.size(); }
    Eigen::Index cols() const { return m_k.size(); }
    void perform_op(const double* in, double* out) const {
        m_t = m_llt.matrixU().solve(Eigen::Map<const Eigen::VectorXd>(in, m_k.size()));
        m_k.apply(m_t.data(), m_u.data());
        Eigen::Map<Eigen::VectorXd>(out, m_k.size()) = m_llt.matrixL().solve(m_u);
    }

private:
    const bake::ScaledStiffness& m_k;
    const Cholesky& m_llt;
    mutable Eigen::VectorXd m_t, m_u;
};

}  // namespace

SelectiveScaling selective_mass(cache::Model& m, double limit) {
    if (!m.filtered.empty())
        throw Exception("selective_mass: the model has filtered elements; scale an unfiltered model");
    if (!(limit > 0))
        throw Exception("selective_mass: the limit must be positive");
    SelectiveScaling r;
    double total = 0;
    for (double v : m.node_mass)
        total += v;
    double added = 0;
    for (std::size_t e = 0; e < m.tet_count(); ++e) {
        if (!(m.omega2[e] > limit))
            continue;
        const double beta = m.omega2[e] / limit - 1.0;
        const double me = corner_mass(m, e);
        r.elements.push_back(static_cast<std::int32_t>(e));
        r.beta.push_back(beta);
        added += 3.0 * beta *
                 me;  // trace of βe me (I₄ − 1·1ᵀ/4): the mass per direction the deformation modes gain
        m.omega2[e] = limit;
    }
    r.added_mass_percent = total > 0 ? 100.0 * added / total : 0.0;
    return r;
}

void gravity_on_physical_mass(runtime::Scene& scene, std::span<const double> physical_mass,
                              std::span<const std::uint8_t> fixed) {
    const runtime::Vec3d g = scene.gravity;
    if (g == runtime::Vec3d{0, 0, 0})
        return;
    if (!fixed.empty() && fixed.size() != physical_mass.size())
        throw Exception("gravity_on_physical_mass: the fixed mask has the wrong size");
    for (std::size_t i = 0; i < physical_mass.size(); ++i)
        if (fixed.empty() || !fixed[i]) {
            const double m = physical_mass[i];
            scene.loads.push_back({static_cast<std::int32_t>(i), {m * g[0], m * g[1], m * g[2]}});
        }
    scene.gravity = {0, 0, 0};
}

LambdaMax selective_lambda_max(const cache::Model& model, std::span<const std::uint8_t> fixed,
                               const SelectiveScaling& sms, const LanczosSettings& s) {
    const std::vector<double> ones(model.node_count(), 1.0);
    const bake::ScaledStiffness k = operator_of(model, fixed, ones);
    SelectiveProduct::Cholesky llt(selective_mass_matrix(model, fixed, sms));
    if (llt.info() != Eigen::Success)
        throw Exception("selective_lambda_max: M + Λ is not positive definite");
    SelectiveProduct prod(k, llt);
    LambdaMax r;
    r.free_dofs = static_cast<std::size_t>(k.size());
    const Eigen::Index ncv = std::min<Eigen::Index>(std::max(s.subspace, 3), k.size());
    if (k.size() < 3 || ncv >= k.size()) {
        r.lambda_max = selective_lambda_max_dense(model, fixed, sms);
        return r;
    }
    Spectra::SymEigsSolver<SelectiveProduct> eigs(prod, 1, ncv);
    eigs.init();
    const Eigen::Index found = eigs.compute(Spectra::SortRule::LargestAlge, s.max_restarts, s.tolerance);
    r.restarts = static_cast<int>(eigs.num_iterations());
    r.converged = found >= 1 && eigs.info() == Spectra::CompInfo::Successful;
    if (!r.converged)
        throw Exception("selective_lambda_max: Lanczos did not converge");
    r.lambda_max = eigs.eigenvalues()(0);
    return r;
}

double selective_lambda_max_dense(const cache::Model& model, std::span<const std::uint8_t> fixed,
                                  const SelectiveScaling& sms) {
    const std::vector<double> ones(model.node_count(), 1.0);
    const Eigen::MatrixXd k = operator_of(model, fixed, ones).dense();
    const Eigen::MatrixXd b = Eigen::MatrixXd(selective_mass_matrix(model, fixed, sms));
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(k, b, Eigen::EigenvaluesOnly);
    if (es.info() != Eigen::Success)
        throw Exception("selective_lambda_max_dense: the eigensolver failed");
    return es.eigenvalues().maxCoeff();
}

double global_lambda_max_dense(const cache::Model& model, std::span<const std::uint8_t> fixed) {
    const Eigen::MatrixXd a = operator_of(model, fixed).dense();
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(a, Eigen::EigenvaluesOnly);
    if (es.info() != Eigen::Success)
        throw Exception("global_lambda_max_dense: the eigensolver failed");
    return es.eigenvalues().maxCoeff();
}

// ---------------------------------------------------------------------------------------------
// Steps, mass scaling

double stable_step(double omega2, Integrator integrator, double damping, double safety) {
    if (!(omega2 > 0))
        throw Exception("stable_step: omega^2 must be positive");
    const double omega = std::sqrt(omega2);
    // g(Δt) = ω Δt − safety · c(α, Δt) grows with Δt (c falls with Δt); g(0) < 0.
    auto g = [&](double dt) {
        return omega * dt - safety * runtime::stability_radius(integrator, damping, dt);
    };
    double lo = 0, hi = 2.0 * safety / omega;
    while (g(hi) < 0)
        hi *= 2;
    for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
        const double mid = 0.5 * (lo + hi);
        (g(mid) < 0 ? lo : hi) = mid;
    }
    return lo;
}

MassScaling scale_mass(cache::Model& m, double limit) {
    if (!m.filtered.empty())
        throw Exception("scale_mass: the model has filtered elements; scale an unfiltered model");
    if (!(limit > 0))
        throw Exception("scale_mass: the limit must be positive");
    MassScaling r;
    double before = 0;
    for (double v : m.node_mass)
        before += v;
    for (std::size_t e = 0; e < m.tet_count(); ++e) {
        if (!(m.omega2[e] > limit))
            continue;
        const double me = corner_mass(m, e);
        const double added = me * (m.omega2[e] / limit - 1.0);
        for (int j = 0; j < 4; ++j)
            m.node_mass[static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(j)])] += added;
        m.omega2[e] = limit;
        r.added_mass += 4 * added;
        ++r.scaled_elements;
    }
    r.added_mass_percent = before > 0 ? 100.0 * r.added_mass / before : 0.0;
    return r;
}

cache::Model unfiltered(const cache::Model& model) {
    cache::Model m = model;
    m.filtered.clear();
    m.filtered_stiffness.clear();
    std::fill(m.filtered_modes.begin(), m.filtered_modes.end(), std::uint8_t{0});
    std::fill(m.constraint_kind.begin(), m.constraint_kind.end(),
              static_cast<std::uint8_t>(ConstraintKind::none));
    m.edge_nodes.clear();
    m.edge_rest.clear();
    m.height_nodes.clear();
    m.height_rest.clear();
    m.volume_nodes.clear();
    m.volume_rest.clear();
    m.modal_element.clear();
    m.modal_vectors.clear();
    m.info.selection = FilterSelection::element_bound;
    m.info.certified_lambda = 0;
    m.info.treatment = Treatment::none;
    return m;
}

}  // namespace stab::bench
