// SPDX-License-Identifier: MIT
// The certified selection (docs/accuracy.md): it filters the fewest elements, in decreasing global key
// λmax(De^-1/2 Ke De^-1/2) (assembled corner masses), for which
// the global spectrum of the certificate operator is under the limit; checked against a dense
// eigensolver (certificate holds, one element fewer breaks it), on the wedge stack, jittered and
// cut cubes, and through Lanczos on larger meshes. Modal vectors are the clamped modes.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/bake/spectrum.hpp"
#include "stab/bake/validate.hpp"
#include "stab/core/stability.hpp"
#include "stab/core/error.hpp"
#include "model_corners.hpp"
#include "test_meshes.hpp"

using namespace stab;

namespace {

using test::corners;

/// The certificate operator M^-1/2 (K − γ Σ_{e in set} ΔKe) M^-1/2, with ΔKe = Ke − K'e where
/// K'e is the filter at the model's limit.
bake::ScaledStiffness certificate(const stab::Model& m, std::span<const std::uint8_t> fixed,
                                  const std::vector<std::int32_t>& set, double gamma) {
    std::vector<std::uint8_t> in(m.tet_count(), 0);
    for (auto e : set)
        in[static_cast<std::size_t>(e)] = 1;
    return bake::ScaledStiffness(m.tets, m.node_mass, fixed, [&](std::size_t e) -> element::Mat12 {
        const element::Mat12 k = element::stiffness(corners(m, e), m.info.material);
        if (!in[e])
            return k;
        const double me =
            element::corner_mass(element::signed_volume(corners(m, e)), m.info.material.density);
        const element::Mat12 kp = element::filter_stiffness(k, me * m.info.omega2_limit).stiffness;
        return k - gamma * (k - kp);
    });
}

double dense_lambda(const bake::ScaledStiffness& op) {
    return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(op.dense(), Eigen::EigenvaluesOnly)
        .eigenvalues()
        .maxCoeff();
}

stab::Model bake_with(const TetMesh& mesh, double dt, Treatment t, FilterSelection sel, bake::Summary* sum,
                      double damping = 0.0) {
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.dt = dt;
    s.damping = damping;
    s.threads = 1;
    s.treatment = t;
    s.selection = sel;
    return bake::bake(mesh, s, sum);
}

/// The selection's rank key, computed here from scratch: λmax of De^-1/2 Ke De^-1/2 over the
/// element's free DOFs, De the assembled corner masses (a lower bound on λmax(M⁻¹K) while e is
/// unfiltered), rounded to 30 significant bits as the bake does.
double global_key(const stab::Model& m, std::span<const std::uint8_t> fixed, std::size_t e) {
    const element::Mat12 k = element::stiffness(corners(m, e), m.info.material);
    element::Vec12 w;
    for (int a = 0; a < 4; ++a) {
        const auto node = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(a)]);
        const bool is_fixed = !fixed.empty() && fixed[node];
        for (int c = 0; c < 3; ++c)
            w(3 * a + c) = is_fixed ? 0.0 : 1 / std::sqrt(m.node_mass[node]);
    }
    const element::Mat12 scaled = w.asDiagonal() * k * w.asDiagonal();
    const double top =
        Eigen::SelfAdjointEigenSolver<element::Mat12>(scaled, Eigen::EigenvaluesOnly).eigenvalues()(11);
    int exponent = 0;
    const double mantissa = std::frexp(top, &exponent);
    return std::ldexp(std::round(std::ldexp(mantissa, 30)), exponent - 30);
}

/// The element-bound candidates of a model baked at its dt, in decreasing global key (ties in
/// decreasing ω²e, then by index).
std::vector<std::int32_t> candidates(const stab::Model& m, std::span<const std::uint8_t> fixed) {
    std::vector<std::int32_t> c;
    for (std::size_t e = 0; e < m.tet_count(); ++e)
        if (m.omega2[e] > m.info.omega2_limit)
            c.push_back(static_cast<std::int32_t>(e));
    std::stable_sort(c.begin(), c.end(), [&](auto a, auto b) {
        return m.omega2[static_cast<std::size_t>(a)] > m.omega2[static_cast<std::size_t>(b)];
    });
    std::vector<double> key(m.tet_count(), 0.0);
    for (auto e : c)
        key[static_cast<std::size_t>(e)] = global_key(m, fixed, static_cast<std::size_t>(e));
    std::stable_sort(c.begin(), c.end(), [&](auto a, auto b) {
        return key[static_cast<std::size_t>(a)] > key[static_cast<std::size_t>(b)];
    });
    return c;
}

/// Checks a certified model against a dense solver: the filtered set is the top k candidates,
/// the certificate holds, and filtering one element fewer breaks it.
void check_certified(const TetMesh& mesh, double dt, Treatment t, const char* what) {
    bake::Summary sum, bound_sum;
    const stab::Model m = bake_with(mesh, dt, t, FilterSelection::certified, &sum);
    bake_with(mesh, dt, t, FilterSelection::element_bound, &bound_sum);
    SCOPED_TRACE(what);
    EXPECT_EQ(m.info.selection, FilterSelection::certified);
    EXPECT_EQ(sum.candidates, bound_sum.filtered_elements);
    EXPECT_LE(sum.filtered_elements, sum.candidates);
    const double gamma = 1.0;  // the certificate operator is M⁻¹K' for every treatment
    const double accept = (1 - 0.01) * m.info.omega2_limit;
    const std::vector<std::uint8_t> fixed = mesh.fixed;
    const auto cand = candidates(m, fixed);
    ASSERT_EQ(cand.size(), sum.candidates);
    const std::size_t k = sum.filtered_elements;
    // The floor: every candidate whose own key exceeds the limit is filtered, and counted.
    std::size_t necessary = 0;
    for (auto e : cand)
        if (global_key(m, fixed, static_cast<std::size_t>(e)) > m.info.omega2_limit) {
            ++necessary;
            EXPECT_TRUE(std::binary_search(m.filtered.begin(), m.filtered.end(), e))
                << "element " << e << " must be filtered";
        }
    EXPECT_EQ(sum.necessary, necessary);
    EXPECT_LE(necessary, k);
    std::vector<std::int32_t> top(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(k));
    std::vector<std::int32_t> sorted_top = top;
    std::sort(sorted_top.begin(), sorted_top.end());
    EXPECT_EQ(sorted_top, m.filtered);
    const double lambda = dense_lambda(certificate(m, fixed, top, gamma));
    EXPECT_LE(lambda, accept * (1 + 1e-8));
    EXPECT_NEAR(m.info.certified_lambda, lambda, 1e-6 * lambda);
    if (k > 0) {
        top.pop_back();
        EXPECT_GT(dense_lambda(certificate(m, fixed, top, gamma)), accept * (1 - 1e-8))
            << "one fewer must fail";
    }
}

}  // namespace

TEST(Certified, WedgeStackFiltersFewerAndHoldsExplicitAndImplicit) {
    const TetMesh mesh = test::held_wedge_stack();
    bake::Summary probe;
    bake_with(mesh, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    for (double f : {5.0, 10.0, 20.0}) {
        check_certified(mesh, f * probe.dt_critical_unfiltered, Treatment::class_constraints, "explicit");
        check_certified(mesh, f * probe.dt_critical_unfiltered, Treatment::implicit, "implicit");
    }
    bake::Summary a, b;
    bake_with(mesh, 5 * probe.dt_critical_unfiltered, Treatment::implicit, FilterSelection::certified, &a);
    bake_with(mesh, 5 * probe.dt_critical_unfiltered, Treatment::implicit, FilterSelection::element_bound,
              &b);
    EXPECT_LT(a.filtered_elements, b.filtered_elements);
}

TEST(Certified, JitteredAndCutCubes) {
    const TetMesh jitter = test::jittered_cube();
    bake::Summary probe;
    bake_with(jitter, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    check_certified(jitter, 4 * probe.dt_critical_unfiltered, Treatment::class_constraints,
                    "jittered explicit");
    check_certified(jitter, 4 * probe.dt_critical_unfiltered, Treatment::implicit, "jittered implicit");
}

TEST(Certified, NothingFilteredBelowTheGlobalCriticalStep) {
    // Well-shaped cubes: the element bound is pessimistic, so a step above it but below the
    // global critical step needs no filtering at all.
    const TetMesh mesh = bake::cube_mesh(3);
    bake::Summary probe, sum;
    bake_with(mesh, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    const stab::Model m = bake_with(mesh, 1.2 * probe.dt_critical_unfiltered, Treatment::class_constraints,
                                    FilterSelection::certified, &sum);
    EXPECT_GT(sum.candidates, 0u);
    EXPECT_EQ(sum.filtered_elements, 0u);
    EXPECT_TRUE(m.filtered.empty());
    EXPECT_LE(m.info.certified_lambda, m.info.omega2_limit);
    EXPECT_EQ(sum.lanczos_runs, 1);
}

TEST(Certified, LanczosAgreesWithTheDenseSolver) {
    const TetMesh mesh = bake::cut_cube_mesh(3);
    bake::Summary probe;
    const stab::Model m = bake_with(mesh, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    const auto op = certificate(m, {}, {}, 1.0);
    Eigen::VectorXd warm;
    const bake::LambdaMax cold = bake::lambda_max(op, {}, &warm);
    const double dense = dense_lambda(op);
    EXPECT_NEAR(cold.lambda_max, dense, 1e-8 * dense);
    EXPECT_LE(cold.lambda_max, dense * (1 + 1e-12)) << "a Ritz value never exceeds λmax";
    const bake::LambdaMax again = bake::lambda_max(op, {}, &warm);  // warm start from the Ritz vector
    EXPECT_NEAR(again.lambda_max, dense, 1e-8 * dense);
    EXPECT_LE(again.restarts, cold.restarts);
}

TEST(Certified, ModalVectorsAreTheClampedModes) {
    const TetMesh mesh = bake::wedge_stack();
    bake::Summary probe, sum;
    bake_with(mesh, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    const stab::Model m = bake_with(mesh, 10 * probe.dt_critical_unfiltered, Treatment::modal_constraints,
                                    FilterSelection::element_bound, &sum);
    ASSERT_EQ(m.modal_element.size(), sum.filtered_modes);
    ASSERT_GT(m.modal_element.size(), 0u);
    EXPECT_TRUE(m.edge_rest.empty());
    for (std::size_t j = 0; j < m.modal_element.size(); ++j) {
        const auto e = static_cast<std::size_t>(m.modal_element[j]);
        EXPECT_EQ(static_cast<ConstraintKind>(m.constraint_kind[e]), ConstraintKind::modal);
        const element::Vec12 phi = Eigen::Map<const element::Vec12>(&m.modal_vectors[12 * j]);
        EXPECT_NEAR(phi.norm(), 1.0, 1e-12);
        const element::Corners x = corners(m, e);
        const element::Mat12 k = element::stiffness(x, m.info.material);
        const double me = element::corner_mass(element::signed_volume(x), m.info.material.density);
        // An eigenvector of Ke whose eigenvalue the filter clamped.
        const double rayleigh = phi.dot(k * phi);
        EXPECT_GT(rayleigh, me * m.info.omega2_limit);
        EXPECT_LT((k * phi - rayleigh * phi).norm(), 1e-8 * rayleigh);
        // Orthogonal to the rigid modes: translations and infinitesimal rotations.
        for (int a = 0; a < 3; ++a) {
            element::Vec12 t = element::Vec12::Zero();
            for (int c = 0; c < 4; ++c)
                t(3 * c + a) = 1;
            EXPECT_NEAR(phi.dot(t), 0, 1e-9);
            element::Vec12 r;
            for (int c = 0; c < 4; ++c)
                r.segment<3>(3 * c) = element::Vec3::Unit(a).cross(x.col(c) - x.rowwise().mean());
            EXPECT_NEAR(phi.dot(r), 0, 1e-9 * r.norm());
        }
    }
}

// The filter clamps to the limit and the certificate accepts (1 − margin) of it, so where clamped
// elements alone set the spectrum (here one tet, filtered) no selection is certified: the bake
// then returns every candidate filtered, the element-bound model, which its element bound
// certifies, and says so in the model and the summary. Before, it stopped with an error.
TEST(Certified, WhereNoSelectionIsCertifiedTheModelIsTheElementBoundOne) {
    TetMesh mesh;
    mesh.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.3, 0.2, 0.9}};
    mesh.tets = {{0, 1, 2, 3}};
    bake::Summary probe;
    bake_with(mesh, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    const double dt = 3 * probe.dt_critical_unfiltered;
    for (const Treatment t : {Treatment::implicit, Treatment::hybrid}) {
        bake::Summary certified, plain;
        const stab::Model c = bake_with(mesh, dt, t, FilterSelection::certified, &certified);
        const stab::Model e =
            bake_with(mesh, dt, Treatment::implicit, FilterSelection::element_bound, &plain);
        ASSERT_EQ(e.filtered.size(), 1u);
        EXPECT_EQ(c.info.selection, FilterSelection::element_bound);
        EXPECT_EQ(certified.selection, FilterSelection::element_bound);
        EXPECT_EQ(c.info.certified_lambda, 0.0);
        EXPECT_EQ(c.filtered, e.filtered);
        EXPECT_EQ(c.filtered_stiffness, e.filtered_stiffness);
        EXPECT_EQ(c.node_mass, e.node_mass);  // the hybrid adds no mass
        EXPECT_LE(stab::certified_omega2(c), c.info.omega2_limit);
        EXPECT_GT(certified.certified_lambda, (1 - bake::Settings{}.certify_margin) * c.info.omega2_limit);
    }
}

// Above certify-max-elements the certified selection gives way to the element bound: the same
// model as an element-bound bake, a note that names the limit, and a hash of its own; at the
// limit it certifies, with the identity of a bake without a limit.
TEST(Certified, AMeshAboveCertifyMaxElementsTakesTheElementBound) {
    const TetMesh mesh = test::held_wedge_stack();
    bake::Summary probe;
    bake_with(mesh, 1e-9, Treatment::none, FilterSelection::element_bound, &probe);
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.dt = 5 * probe.dt_critical_unfiltered;  // where certified filters fewer
    s.threads = 1;
    s.treatment = Treatment::implicit;
    s.selection = FilterSelection::certified;
    const stab::Model unlimited = bake::bake(mesh, s);

    s.certify_max_elements = mesh.tets.size() - 1;
    bake::Summary over;
    const stab::Model above = bake::bake(mesh, s, &over);
    s.selection = FilterSelection::element_bound;
    s.certify_max_elements = 0;
    const stab::Model bound = bake::bake(mesh, s);
    EXPECT_EQ(above.info.selection, FilterSelection::element_bound);
    EXPECT_EQ(over.selection, FilterSelection::element_bound);
    EXPECT_EQ(over.lanczos_runs, 0);
    EXPECT_NE(over.selection_note.find("certify-max-elements (" + std::to_string(mesh.tets.size() - 1) + ")"),
              std::string::npos)
        << over.selection_note;
    EXPECT_EQ(above.filtered, bound.filtered);
    EXPECT_EQ(above.filtered_stiffness, bound.filtered_stiffness);
    EXPECT_GT(above.filtered.size(), unlimited.filtered.size());
    EXPECT_NE(above.info.settings_hash, unlimited.info.settings_hash);

    s.selection = FilterSelection::certified;
    s.certify_max_elements = mesh.tets.size();
    bake::Summary at;
    const stab::Model at_limit = bake::bake(mesh, s, &at);
    EXPECT_EQ(at_limit.info.selection, FilterSelection::certified);
    EXPECT_TRUE(at.selection_note.empty()) << at.selection_note;
    EXPECT_EQ(at_limit.filtered, unlimited.filtered);
    EXPECT_EQ(at_limit.info.settings_hash, unlimited.info.settings_hash);
}

// The certificate's operator, assembled in place, is M^-1/2 K M^-1/2 entry for entry (against a
// dense sum of the element matrices, with a node fixed), and its product is the same to the bit
// on one thread and on all (each row summed in one thread, in one order).
TEST(Certified, TheOperatorIsTheScaledStiffnessOnAnyThreadCount) {
    const Material mat{1e4, 0.3, 1000};
    // Element t of a mesh: its corners, its stiffness, and the mesh's tets as one flat array.
    auto mesh_corners = [](const TetMesh& m, std::size_t t) {
        element::Corners x;
        for (int i = 0; i < 4; ++i)
            for (int k = 0; k < 3; ++k)
                x(k, i) = m.points[static_cast<std::size_t>(m.tets[t][static_cast<std::size_t>(i)])]
                                  [static_cast<std::size_t>(k)];
        return x;
    };
    auto flat_tets = [](const TetMesh& m) {
        std::vector<std::int32_t> tets;
        for (const auto& t : m.tets)
            tets.insert(tets.end(), t.begin(), t.end());
        return tets;
    };

    const TetMesh small = test::jittered_cube();
    std::vector<double> mass(small.points.size(), 0.0);
    for (std::size_t t = 0; t < small.tets.size(); ++t)
        for (const auto v : small.tets[t])
            mass[static_cast<std::size_t>(v)] +=
                element::corner_mass(element::signed_volume(mesh_corners(small, t)), mat.density);
    const std::vector<std::int32_t> tets = flat_tets(small);
    std::vector<std::uint8_t> fixed(small.points.size(), 0);
    fixed[3] = 1;
    auto element_matrix = [&](std::size_t e) { return element::stiffness(mesh_corners(small, e), mat); };
    const bake::ScaledStiffness op(tets, mass, fixed, element_matrix);
    const auto dof = op.node_dofs();
    Eigen::MatrixXd expected = Eigen::MatrixXd::Zero(op.size(), op.size());
    for (std::size_t e = 0; e < small.tets.size(); ++e) {
        const element::Mat12 k = element_matrix(e);
        for (int a = 0; a < 4; ++a)
            for (int b = 0; b < 4; ++b) {
                const auto na = static_cast<std::size_t>(tets[4 * e + static_cast<std::size_t>(a)]);
                const auto nb = static_cast<std::size_t>(tets[4 * e + static_cast<std::size_t>(b)]);
                if (dof[na] < 0 || dof[nb] < 0)
                    continue;
                expected.block<3, 3>(3 * dof[na], 3 * dof[nb]) +=
                    k.block<3, 3>(3 * a, 3 * b) / std::sqrt(mass[na] * mass[nb]);
            }
    }
    EXPECT_EQ(op.size(), 3 * static_cast<Eigen::Index>(small.points.size() - 1));
    Eigen::MatrixXd got(op.size(), op.size());
    Eigen::VectorXd unit = Eigen::VectorXd::Zero(op.size());
    for (Eigen::Index j = 0; j < op.size(); ++j) {
        unit(j) = 1;
        op.apply(unit.data(), got.col(j).data());
        unit(j) = 0;
    }
    EXPECT_LE((got - expected).cwiseAbs().maxCoeff(), 1e-12 * expected.cwiseAbs().maxCoeff());

    // Large enough for the threaded product (≥ 10 000 free nodes).
    const TetMesh big = bake::cube_mesh(22, 1.0);
    const std::vector<double> big_mass(big.points.size(), 1.0 / static_cast<double>(big.points.size()));
    bake::ScaledStiffness big_op(flat_tets(big), big_mass, {}, [&](std::size_t e) {
        return element::stiffness(mesh_corners(big, e), mat);
    });
    ASSERT_GE(big_op.size(), 3 * 10000);
    Eigen::VectorXd v = Eigen::VectorXd::LinSpaced(big_op.size(), -1.0, 2.0).array().sin();
    Eigen::VectorXd one(big_op.size()), all(big_op.size());
    big_op.set_threads(1);
    big_op.apply(v.data(), one.data());
    big_op.set_threads(0);
    big_op.apply(v.data(), all.data());
    EXPECT_TRUE(one == all);
    EXPECT_GT(one.norm(), 0);
}
