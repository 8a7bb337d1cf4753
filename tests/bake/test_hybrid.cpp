// SPDX-License-Identifier: MIT
// The hybrid treatment (docs/accuracy.md, "Hybrid"): among the certified selection, the elements
// whose corners' masses need to grow by at most hybrid_mass_limit get that mass instead of the
// implicit treatment. Checked here from scratch: the physical mass is kept, each mass element's
// corners carry at least its factor μe / accepted limit, the rest are exactly the implicit
// certified selection's other elements, and a dense eigensolver confirms the whole model's
// certificate λmax(M'⁻¹(K − Σ ΔKe)) ≤ the accepted limit.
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
#include "hybrid.hpp"  // the bake's own choice (libstab/bake/src), tested directly
#include "model_corners.hpp"
#include "test_meshes.hpp"

using namespace stab;

namespace {

using test::corners;

bake::Settings settings_for(double dt, Treatment t, double mass_limit, FilterSelection selection) {
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.dt = dt;
    s.threads = 1;
    s.treatment = t;
    s.selection = selection;
    s.hybrid_mass_limit = mass_limit;
    return s;
}

stab::Model bake_with(const TetMesh& mesh, double dt, Treatment t, double mass_limit, bake::Summary* sum) {
    return bake::bake(mesh, settings_for(dt, t, mass_limit, FilterSelection::certified), sum);
}

/// The implicit and the hybrid model of `mesh` at `dt` on one selection, with their summaries;
/// the hybrid says what it was baked as.
struct BakedPair {
    bake::Summary is, hs;
    stab::Model imp, hyb;
};
BakedPair bake_pair(const TetMesh& mesh, double dt, double mass_limit, FilterSelection selection) {
    BakedPair p;
    p.imp = bake::bake(mesh, settings_for(dt, Treatment::implicit, mass_limit, selection), &p.is);
    p.hyb = bake::bake(mesh, settings_for(dt, Treatment::hybrid, mass_limit, selection), &p.hs);
    EXPECT_EQ(p.hyb.info.treatment, Treatment::hybrid);
    EXPECT_EQ(p.hyb.info.selection, selection);
    return p;
}

/// λmax of M⁻¹(K − Σ_{filtered} ΔKe) by a dense solver, with the model's own (raised) masses.
double dense_certificate(const stab::Model& m, std::span<const std::uint8_t> fixed) {
    std::vector<std::uint8_t> in(m.tet_count(), 0);
    for (auto e : m.filtered)
        in[static_cast<std::size_t>(e)] = 1;
    const bake::ScaledStiffness op(m.tets, m.node_mass, fixed, [&](std::size_t e) -> element::Mat12 {
        const element::Mat12 k = element::stiffness(corners(m, e), m.info.material);
        if (!in[e])
            return k;
        const double me =
            element::corner_mass(element::signed_volume(corners(m, e)), m.info.material.density);
        return element::filter_stiffness(k, me * m.info.omega2_limit).stiffness;
    });
    return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(op.dense(), Eigen::EigenvaluesOnly)
        .eigenvalues()
        .maxCoeff();
}

/// μe: λmax of De^-1/2 Ke De^-1/2 with De the physical assembled corner masses (fixed corners out).
double mu(const stab::Model& m, std::span<const double> physical, std::span<const std::uint8_t> fixed,
          std::size_t e) {
    const element::Mat12 k = element::stiffness(corners(m, e), m.info.material);
    element::Vec12 w;
    for (int a = 0; a < 4; ++a) {
        const auto node = static_cast<std::size_t>(m.tets[4 * e + static_cast<std::size_t>(a)]);
        for (int c = 0; c < 3; ++c)
            w(3 * a + c) = !fixed.empty() && fixed[node] ? 0.0 : 1 / std::sqrt(physical[node]);
    }
    const element::Mat12 scaled = w.asDiagonal() * k * w.asDiagonal();
    return Eigen::SelfAdjointEigenSolver<element::Mat12>(scaled, Eigen::EigenvaluesOnly).eigenvalues()(11);
}

/// The hybrid model at `dt` against the implicit certified one, with every property above.
void check_hybrid(const TetMesh& mesh, double dt, double mass_limit, const char* what) {
    SCOPED_TRACE(what);
    const auto [is, hs, imp, hyb] = bake_pair(mesh, dt, mass_limit, FilterSelection::certified);
    const std::vector<std::uint8_t>& fixed = mesh.fixed;
    const double accept = (1 - 0.01) * hyb.info.omega2_limit;

    // Mass is only added, and the physical part is the implicit model's mass.
    std::vector<double> physical(hyb.node_count());
    for (std::size_t i = 0; i < hyb.node_count(); ++i) {
        const double added = hyb.added_mass.empty() ? 0.0 : hyb.added_mass[i];
        EXPECT_GE(added, 0.0);
        physical[i] = hyb.node_mass[i] - added;
        EXPECT_NEAR(physical[i], imp.node_mass[i], 1e-12 * imp.node_mass[i]) << "node " << i;
    }
    EXPECT_EQ(hyb.added_mass.empty(), hs.mass_elements == 0);

    // The implicit certified selection splits into the hybrid's implicit elements and its mass ones.
    EXPECT_EQ(hs.filtered_elements + hs.mass_elements, is.filtered_elements);
    EXPECT_TRUE(
        std::includes(imp.filtered.begin(), imp.filtered.end(), hyb.filtered.begin(), hyb.filtered.end()));
    std::size_t mass_elements = 0;
    for (auto e : imp.filtered) {
        if (std::binary_search(hyb.filtered.begin(), hyb.filtered.end(), e))
            continue;
        ++mass_elements;
        const auto t = static_cast<std::size_t>(e);
        const double s = mu(hyb, physical, fixed, t) / accept;
        EXPECT_GT(s, 1.0 - 1e-9) << "element " << e << " needed no mass";
        EXPECT_LE(s - 1, mass_limit * (1 + 1e-6) + 1e-9) << "element " << e << " costs more than the limit";
        for (int a = 0; a < 4; ++a) {
            const auto node = static_cast<std::size_t>(hyb.tets[4 * t + static_cast<std::size_t>(a)]);
            if (fixed.empty() || !fixed[node]) {
                EXPECT_GE(hyb.node_mass[node], physical[node] * s * (1 - 1e-6)) << "element " << e;
            }
        }
        EXPECT_EQ(hyb.filtered_modes[t], 0) << "a mass element keeps its whole stiffness";
    }
    EXPECT_EQ(mass_elements, hs.mass_elements);
    double added = 0, total = 0;
    for (std::size_t i = 0; i < hyb.node_count(); ++i) {
        added += hyb.node_mass[i] - physical[i];
        total += physical[i];
    }
    EXPECT_NEAR(hs.added_mass_fraction, added / total, 1e-12);

    // The whole model is certified, by the eigensolver and by the estimate it stores.
    const double lambda = dense_certificate(hyb, fixed);
    EXPECT_LE(lambda, accept * (1 + 1e-8));
    EXPECT_NEAR(hyb.info.certified_lambda, lambda, 1e-6 * lambda);
}

double critical_step(const TetMesh& mesh) {
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.dt = 1e-9;
    s.threads = 1;
    s.treatment = Treatment::none;
    bake::Summary probe;
    bake::bake(mesh, s, &probe);
    return probe.dt_critical_unfiltered;
}

stab::Model bake_on_element_bound(const TetMesh& mesh, double dt, Treatment t, double mass_limit,
                                  bake::Summary* sum) {
    return bake::bake(mesh, settings_for(dt, t, mass_limit, FilterSelection::element_bound), sum);
}

/// The element-bound hybrid at `dt` against the implicit element-bound model: the physical mass
/// is kept; the implicit model's filtered elements split into the hybrid's implicit ones and its
/// mass ones; each node carries exactly the mass its mass elements add, (ω²e / limit − 1)·me at
/// each free corner, and at most `mass_limit` of its physical mass; the runtime's bound is the
/// limit; and a dense eigensolver confirms λmax(M'⁻¹(K − Σ ΔKe)) ≤ the limit with no estimate.
/// Returns {mass elements, implicit elements}.
std::pair<std::size_t, std::size_t> check_element_bound_hybrid(const TetMesh& mesh, double dt,
                                                               double mass_limit, const std::string& what) {
    SCOPED_TRACE(what);
    const auto [is, hs, imp, hyb] = bake_pair(mesh, dt, mass_limit, FilterSelection::element_bound);
    EXPECT_EQ(hyb.info.certified_lambda, 0.0);
    const std::vector<std::uint8_t>& fixed = mesh.fixed;
    const double limit = hyb.info.omega2_limit;
    const double rho = hyb.info.material.density;

    EXPECT_EQ(hs.filtered_elements + hs.mass_elements, is.filtered_elements);
    EXPECT_TRUE(
        std::includes(imp.filtered.begin(), imp.filtered.end(), hyb.filtered.begin(), hyb.filtered.end()));
    std::vector<double> expected(hyb.node_count(), 0.0);
    std::size_t mass_elements = 0;
    for (auto e : imp.filtered) {
        if (std::binary_search(hyb.filtered.begin(), hyb.filtered.end(), e))
            continue;
        ++mass_elements;
        const auto t = static_cast<std::size_t>(e);
        EXPECT_EQ(hyb.filtered_modes[t], 0) << "a mass element keeps its whole stiffness";
        EXPECT_EQ(hyb.omega2[t], limit) << "element " << e << ": its bound over the scaled corner mass";
        const double me = element::corner_mass(element::signed_volume(corners(hyb, t)), rho);
        for (int a = 0; a < 4; ++a) {
            const auto node = static_cast<std::size_t>(hyb.tets[4 * t + static_cast<std::size_t>(a)]);
            expected[node] += me * (imp.omega2[t] / limit - 1);
        }
    }
    EXPECT_EQ(mass_elements, hs.mass_elements);
    EXPECT_EQ(hyb.added_mass.empty(),
              std::none_of(expected.begin(), expected.end(), [](double a) { return a > 0; }));
    for (std::size_t i = 0; i < hyb.node_count(); ++i) {
        const double added = hyb.added_mass.empty() ? 0.0 : hyb.added_mass[i];
        EXPECT_NEAR(hyb.node_mass[i] - added, imp.node_mass[i], 1e-12 * imp.node_mass[i]) << "node " << i;
        EXPECT_NEAR(added, expected[i], 1e-12 * imp.node_mass[i]) << "node " << i;
        if (fixed.empty() || !fixed[i]) {
            EXPECT_LE(added, mass_limit * imp.node_mass[i] * (1 + 1e-12))
                << "node " << i << " is over its budget";
        }
    }
    EXPECT_EQ(stab::certified_omega2(hyb), hs.filtered_elements + hs.mass_elements > 0
                                               ? limit
                                               : *std::max_element(imp.omega2.begin(), imp.omega2.end()));
    const double lambda = dense_certificate(hyb, fixed);
    EXPECT_LE(lambda, limit * (1 + 1e-9)) << "the element bound does not hold";
    // The mass at fixed corners keeps the bound for a scene that frees every node.
    const double lambda_free = dense_certificate(hyb, {});
    EXPECT_LE(lambda_free, limit * (1 + 1e-9)) << "the element bound does not hold with every node free";
    return {hs.mass_elements, hs.filtered_elements};
}

}  // namespace

TEST(HybridElementBound, WedgeStackAndJitteredCubeAreCertifiedByTheElementBound) {
    std::size_t mass = 0, implicit = 0, both = 0;
    for (const auto& [name, mesh] :
         {std::pair{"wedges", test::held_wedge_stack()}, std::pair{"jittered", test::jittered_cube()}}) {
        const double dt0 = critical_step(mesh);
        for (double f : {2.0, 5.0, 20.0})
            for (double limit : {0.0, 0.05, 1.0, 1e3}) {
                const auto [m, i] = check_element_bound_hybrid(
                    mesh, f * dt0, limit,
                    std::string(name) + " x" + std::to_string(f) + " limit " + std::to_string(limit));
                mass += m;
                implicit += i;
                both += m > 0 && i > 0 ? 1 : 0;
                if (limit == 0.0) {
                    EXPECT_EQ(m, 0u) << "a zero limit adds no mass";
                }
            }
    }
    EXPECT_GT(mass, 0u) << "no element ever got mass: the test shows nothing";
    EXPECT_GT(both, 0u) << "no bake mixed the two treatments: the budget is never binding";
}

// A certified hybrid bake that gives way to the element bound (a mesh above certify-max-elements)
// is the element-bound hybrid's model: the same mass elements, masses and filtered elements.
TEST(HybridElementBound, ACertifiedBakeThatFallsBackIsTheElementBoundHybrid) {
    const TetMesh mesh = test::held_wedge_stack();
    const double dt = 5 * critical_step(mesh);
    bake::Summary eb_sum, fb_sum;
    const stab::Model eb = bake_on_element_bound(mesh, dt, Treatment::hybrid, 1.0, &eb_sum);
    bake::Settings s = settings_for(dt, Treatment::hybrid, 1.0, FilterSelection::certified);
    s.certify_max_elements = 1;
    const stab::Model fb = bake::bake(mesh, s, &fb_sum);
    EXPECT_EQ(fb.info.selection, FilterSelection::element_bound);
    ASSERT_GT(eb_sum.mass_elements, 0u) << "no element got mass: the test shows nothing";
    EXPECT_EQ(fb_sum.mass_elements, eb_sum.mass_elements);
    EXPECT_EQ(fb.filtered, eb.filtered);
    EXPECT_EQ(fb.node_mass, eb.node_mass);
    EXPECT_EQ(fb.added_mass, eb.added_mass);
    EXPECT_EQ(fb.omega2, eb.omega2);
}

// The choice takes the cheapest elements first: of two that share a node whose budget holds only
// one, the one adding less gets mass and the other the implicit treatment.
TEST(HybridElementBound, TheCheaperOfTwoElementsSharingANodeGetsTheBudget) {
    const std::vector<std::int32_t> tets = {0, 1, 2, 3, 0, 4, 5, 6};
    const std::vector<double> mass(7, 1.0);
    const std::vector<std::int32_t> candidates = {1, 0};
    const std::vector<double> omega2 = {3.0, 2.0};  // adds 2 me and 1 me at each corner
    const std::vector<double> me = {0.2, 0.2};
    const auto c =
        bake::detail::choose_element_bound_hybrid(tets, mass, {}, candidates, omega2, me, 1.0, 0.5);
    ASSERT_EQ(c.mass.size(), 2u);
    EXPECT_EQ(c.mass[0], 0) << "element 1 adds 0.4 at node 0; with element 0's 0.2 that is over 0.5";
    EXPECT_EQ(c.mass[1], 1);
    EXPECT_EQ(c.mass_elements, 1u);
    EXPECT_DOUBLE_EQ(c.added[0], 0.2);
    EXPECT_DOUBLE_EQ(c.added[4], 0.0);
    // With node 0 fixed its budget no longer binds: both get mass, node 0 (free of cost) all of it.
    const std::vector<std::uint8_t> fixed = {1, 0, 0, 0, 0, 0, 0};
    const auto f =
        bake::detail::choose_element_bound_hybrid(tets, mass, fixed, candidates, omega2, me, 1.0, 0.5);
    EXPECT_EQ(f.mass_elements, 2u);
    EXPECT_DOUBLE_EQ(f.added[0], 0.6);
    EXPECT_DOUBLE_EQ(f.added[4], 0.4);
}

TEST(Hybrid, WedgeStackSplitsTheCertifiedSelectionAndStaysCertified) {
    const TetMesh mesh = test::held_wedge_stack();
    const double dt0 = critical_step(mesh);
    std::size_t mass_somewhere = 0;
    for (double f : {2.0, 5.0, 10.0, 20.0})
        for (double limit : {0.05, 0.5, 1e3}) {
            bake::Summary hs;
            bake_with(mesh, f * dt0, Treatment::hybrid, limit, &hs);
            mass_somewhere += hs.mass_elements;
            check_hybrid(mesh, f * dt0, limit,
                         ("x" + std::to_string(f) + " limit " + std::to_string(limit)).c_str());
        }
    EXPECT_GT(mass_somewhere, 0u) << "the cost model never chose mass: the test shows nothing";
}

TEST(Hybrid, JitteredCubeStaysCertified) {
    const TetMesh jitter = test::jittered_cube();
    const double dt0 = critical_step(jitter);
    for (double limit : {0.05, 1e3})
        check_hybrid(jitter, 4 * dt0, limit, ("jittered, limit " + std::to_string(limit)).c_str());
}

TEST(Hybrid, ZeroMassLimitIsTheImplicitCertifiedModel) {
    const TetMesh mesh = test::held_wedge_stack();
    const double dt = 10 * critical_step(mesh);
    const auto [is, hs, imp, hyb] = bake_pair(mesh, dt, 0.0, FilterSelection::certified);
    EXPECT_EQ(hs.mass_elements, 0u);
    EXPECT_TRUE(hyb.added_mass.empty());
    EXPECT_EQ(hyb.filtered, imp.filtered);
    EXPECT_EQ(hyb.filtered_stiffness, imp.filtered_stiffness);
    EXPECT_EQ(hyb.node_mass, imp.node_mass);
    EXPECT_EQ(hyb.info.certified_lambda, imp.info.certified_lambda);
    EXPECT_NE(hyb.info.settings_hash, imp.info.settings_hash) << "the treatment is part of the identity";
}

TEST(Hybrid, RefusesANegativeLimit) {
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.treatment = Treatment::hybrid;
    s.hybrid_mass_limit = -0.1;
    try {
        bake::check_settings(s);
        ADD_FAILURE() << "a negative mass limit was accepted";
    } catch (const stab::Exception& e) {
        EXPECT_NE(std::string(e.what()).find("hybrid-mass-limit"), std::string::npos) << e.what();
    }
}

// set_mass_scale is the operator of the raised masses, built independently.
TEST(Hybrid, MassScaleIsTheOperatorOfTheRaisedMasses) {
    const TetMesh mesh = bake::cube_mesh(2);
    bake::Settings s;
    s.material = {1e4, 0.3, 0.05};
    s.dt = 1e-9;
    s.threads = 1;
    const stab::Model m = bake::bake(mesh, s);
    auto k = [&](std::size_t e) { return element::stiffness(corners(m, e), m.info.material); };
    std::vector<double> raised = m.node_mass, scale(m.node_count());
    for (std::size_t i = 0; i < m.node_count(); ++i) {
        raised[i] *= 1 + 0.37 * static_cast<double>(i % 4);
        scale[i] = std::sqrt(m.node_mass[i] / raised[i]);
    }
    bake::ScaledStiffness a(m.tets, m.node_mass, {}, k);
    a.set_mass_scale(scale);
    const bake::ScaledStiffness b(m.tets, raised, {}, k);
    EXPECT_LE((a.dense() - b.dense()).norm(), 1e-12 * b.dense().norm());
    a.set_mass_scale({});
    const bake::ScaledStiffness c(m.tets, m.node_mass, {}, k);
    EXPECT_LE((a.dense() - c.dense()).norm(), 1e-14 * c.dense().norm());
    scale[0] = 1.5;
    EXPECT_THROW(a.set_mass_scale(scale), stab::Exception);
}
