// SPDX-License-Identifier: MIT
// The data contracts that have one owner (docs/design.md): the model's rules (stab::check_model)
// refuse the same models in the cache writer and in the runtime; the certificate
// (stab::certified_omega2, largest_stable_dt) decides create() and set_dt() alike; the fixed-node
// selection (runtime::select_fixed) is the one the runtime applies; reading a simulation does
// not change its next step; a Result read the wrong way aborts with a message.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include <gtest/gtest.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/core/model.hpp"
#include "stab/core/stability.hpp"
#include "stab/runtime/simulation.hpp"
#include "test_meshes.hpp"

namespace {

using namespace stab;
using runtime::ErrorCode;
using runtime::Scene;
using runtime::Simulation;
using runtime::StepStatus;

const Material wedge_material{1e4, 0.3, 0.05};
const Material soft{1e5, 0.3, 1000};

Model bake_model(const TetMesh& mesh, const Material& mat, double dt, FilterSelection selection,
                 bake::Summary* summary = nullptr) {
    bake::Settings s;
    s.material = mat;
    s.dt = dt;
    s.threads = 1;
    s.selection = selection;
    return bake::bake(mesh, s, summary);
}

double critical_step(const TetMesh& mesh, const Material& mat) {
    bake::Summary probe;
    bake_model(mesh, mat, 1e-9, FilterSelection::element_bound, &probe);
    return probe.dt_critical_unfiltered;
}

// Largest ω²e of the elements the model leaves unfiltered: what an element-bound rule checks.
double unfiltered_element_bound(const Model& m) {
    std::vector<std::uint8_t> is_filtered(m.tet_count(), 0);
    for (std::int32_t e : m.filtered)
        is_filtered[static_cast<std::size_t>(e)] = 1;
    double w2 = 0;
    for (std::size_t e = 0; e < m.tet_count(); ++e)
        if (!is_filtered[e])
            w2 = std::max(w2, m.omega2[e]);
    return w2;
}

}  // namespace

TEST(Contracts, LargestStableStepIsTheEdgeOfTheStabilityRegion) {
    for (Integrator integ :
         {Integrator::symplectic_euler, Integrator::stormer_verlet, Integrator::fourth_order}) {
        for (double damping : {0.0, 50.0}) {
            SCOPED_TRACE("integrator " + std::to_string(static_cast<int>(integ)) + ", damping " +
                         std::to_string(damping));
            const double omega2 = 4e6;
            const double dt = largest_stable_dt(integ, damping, omega2);
            ASSERT_TRUE(dt > 0 && std::isfinite(dt));
            EXPECT_TRUE(step_is_stable(integ, damping, omega2, dt * (1 - 1e-9)));
            EXPECT_FALSE(step_is_stable(integ, damping, omega2, dt * 1.01));
            EXPECT_NEAR(largest_stable_dt(integ, damping, omega2, 0.5), 0.5 * dt, 0.05 * dt)
                << "safety scales the step";
        }
    }
    EXPECT_EQ(largest_stable_dt(Integrator::backward_euler, 0.0, 4e6),
              std::numeric_limits<double>::infinity());
    EXPECT_TRUE(step_is_stable(Integrator::backward_euler, 0.0, 4e6, 1.0));
}

// The bug this pins: set_dt() used the element bound while create() used the certificate, so a
// certified model could be created at a step that set_dt() then refused.
TEST(Contracts, SetDtAcceptsAStepTheCertificateAllows) {
    const TetMesh mesh = test::held_wedge_stack();  // the certified selection relies on the held ring
    const Model m =
        bake_model(mesh, wedge_material, 5 * critical_step(mesh, wedge_material), FilterSelection::certified);
    ASSERT_EQ(m.info.selection, FilterSelection::certified);
    ASSERT_GT(m.info.certified_lambda, 0);
    const Integrator integ = Integrator::symplectic_euler;
    const double dt_elements =
        largest_stable_dt(integ, 0, std::max(unfiltered_element_bound(m), m.info.omega2_limit));
    const double dt_certified = largest_stable_dt(integ, 0, certified_omega2(m));
    EXPECT_EQ(certified_omega2(m), m.info.certified_lambda);
    ASSERT_LT(dt_elements, dt_certified)
        << "the certified selection must allow more than its elements' bound";
    const double between = 0.5 * (dt_elements + dt_certified);

    Scene scene;  // the model's fixed mask applies
    scene.dt = between;
    auto created = Simulation::create(m, scene);
    ASSERT_TRUE(created.ok()) << created.error().message;

    scene.dt = 0.5 * dt_elements;
    Simulation sim = std::move(Simulation::create(m, scene)).value();
    auto r = sim.set_dt(between);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_EQ(sim.dt(), between);
    EXPECT_EQ(sim.advance(50), StepStatus::ok);

    auto too_long = sim.set_dt(1.05 * dt_certified);
    ASSERT_FALSE(too_long.ok());
    EXPECT_EQ(too_long.error().code, ErrorCode::unstable_step);
    EXPECT_NE(too_long.error().message.find("largest stable"), std::string::npos) << too_long.error().message;
    EXPECT_EQ(sim.dt(), between) << "a refused step leaves Δt as it was";

    scene.dt = 1.05 * dt_certified;
    auto refused = Simulation::create(m, scene);
    ASSERT_FALSE(refused.ok());
    EXPECT_EQ(refused.error().code, ErrorCode::unstable_step);
}

// The bug this pins: energy() and internal_forces() ran a force pass that refined the stored
// rotations, so an observed run left the unobserved one's trajectory.
TEST(Contracts, ReadingEnergyOrForcesLeavesTheNextStepBitIdentical) {
    const TetMesh mesh = bake::wedge_stack();
    const Model m = bake_model(mesh, wedge_material, 20 * critical_step(mesh, wedge_material),
                               FilterSelection::element_bound);
    ASSERT_FALSE(m.filtered.empty()) << "the filtered elements' rotations must be covered too";
    for (Integrator integ : {Integrator::symplectic_euler, Integrator::fourth_order}) {
        SCOPED_TRACE("integrator " + std::to_string(static_cast<int>(integ)));
        Scene scene;
        runtime::FixedSet ring;
        ring.selection = runtime::Selection::nodes;
        ring.nodes = {10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21};
        scene.fixed.push_back(ring);
        scene.integrator = integ;
        scene.gravity = {0, 0, -9.81};
        scene.initial_velocity = {0.2, -0.1, 1.0};
        scene.initial_angular_velocity = {3, -2, 5};
        if (integ == Integrator::fourth_order)
            scene.force_dt = true;  // the filtered model is certified for c = 2
        Simulation quiet = std::move(Simulation::create(m, scene)).value();
        Simulation watched = std::move(Simulation::create(m, scene)).value();
        std::vector<double> forces(watched.positions().size());
        double elastic = 0;
        for (int k = 0; k < 200; ++k) {
            ASSERT_FALSE(is_failure(quiet.step()));
            ASSERT_FALSE(is_failure(watched.step()));
            elastic += watched.energy().elastic;
            ASSERT_TRUE(watched.internal_forces(forces));
        }
        EXPECT_GT(elastic, 0) << "the body deforms: the reads had something to compute";
        ASSERT_EQ(quiet.positions().size(), watched.positions().size());
        EXPECT_EQ(std::memcmp(quiet.positions().data(), watched.positions().data(),
                              quiet.positions().size() * sizeof(double)),
                  0);
        EXPECT_EQ(std::memcmp(quiet.velocities().data(), watched.velocities().data(),
                              quiet.velocities().size() * sizeof(double)),
                  0);
        // The reads still report the state's own values: twice in a row, the same bits.
        const double e1 = watched.energy().elastic, e2 = watched.energy().elastic;
        EXPECT_EQ(e1, e2);
    }
}

// One set of rules: a model the runtime refuses is one the cache refuses to write, with a
// message naming the array, and the reverse (the rules used to differ).
TEST(Contracts, TheCacheAndTheRuntimeRefuseTheSameModels) {
    bake::Settings s;
    s.material = soft;
    s.dt = 1e-5;
    s.threads = 1;
    const Model good = bake::bake(bake::cube_mesh(2, 0.2), s);
    ASSERT_FALSE(check_model(good).has_value());
    ASSERT_TRUE(Simulation::create(good, {}).ok());

    struct Case {
        const char* name;
        void (*spoil)(Model&);
        const char* array;
    };
    const Case cases[] = {
        {"a node without mass", [](Model& m) { m.node_mass[3] = 0; }, "node_mass"},
        {"a negative mass", [](Model& m) { m.node_mass[2] = -1; }, "node_mass"},
        {"shape classes missing", [](Model& m) { m.shape_class.clear(); }, "shape_class"},
        {"a tet repeating a node", [](Model& m) { m.tets[1] = m.tets[0]; }, "tets"},
        {"a non-finite rest position", [](Model& m) { m.rest_positions[4] = std::nan(""); },
         "rest_positions"},
        {"a fixed mask of the wrong size", [](Model& m) { m.fixed.assign(m.node_count() + 1, 0); }, "fixed"},
        {"a filtered element without modes",
         [](Model& m) {
             m.filtered = {0};
             m.filtered_stiffness.assign(144, 0.0);
         },
         "filtered_modes"},
        {"added mass of the wrong size", [](Model& m) { m.added_mass.assign(m.node_count() - 1, 0.0); },
         "added_mass"},
        {"a negative added mass",
         [](Model& m) {
             m.added_mass.assign(m.node_count(), 0.0);
             m.added_mass[1] = -1e-9;
         },
         "added_mass"},
        {"added mass as large as the node's",
         [](Model& m) {
             m.added_mass.assign(m.node_count(), 0.0);
             m.added_mass[2] = m.node_mass[2];
         },
         "added_mass"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        Model m = good;
        c.spoil(m);
        m.info.mesh_hash = mesh_hash(m.rest_positions, m.tets);
        const auto problem = check_model(m);
        ASSERT_TRUE(problem.has_value());
        EXPECT_EQ(problem->array, std::string_view(c.array)) << describe(*problem);

        auto r = Simulation::create(m, {});
        ASSERT_FALSE(r.ok());
        EXPECT_EQ(r.error().code, ErrorCode::invalid_model);
        EXPECT_NE(r.error().message.find(c.array), std::string::npos) << r.error().message;

        try {
            (void)cache::serialize(m);
            ADD_FAILURE() << "the cache wrote a model the runtime refuses";
        } catch (const stab::Exception& e) {
            EXPECT_NE(std::string(e.what()).find(c.array), std::string::npos) << e.what();
        }
    }
}

TEST(Contracts, SelectFixedIsTheSelectionTheRuntimeApplies) {
    bake::Settings s;
    s.material = soft;
    s.dt = 1e-5;
    s.threads = 1;
    const Model m = bake::bake(bake::cube_mesh(3, 0.3), s);
    std::vector<runtime::FixedSet> sets(3);
    sets[0].selection = runtime::Selection::box;
    sets[0].a = {-1, -1, -1};
    sets[0].b = {1, 1, 0.05};
    sets[1].selection = runtime::Selection::half_space;
    sets[1].a = {0.25, 0, 0};
    sets[1].b = {-1, 0, 0};  // keeps x ≥ 0.25
    sets[2].selection = runtime::Selection::nodes;
    sets[2].nodes = {7, 3};
    for (const runtime::FixedSet& fs : sets) {
        SCOPED_TRACE("selection " + std::to_string(static_cast<int>(fs.selection)));
        auto picked = runtime::select_fixed(m.rest_positions, fs);
        ASSERT_TRUE(picked.ok()) << picked.error().message;
        ASSERT_FALSE(picked.value().empty());
        std::vector<std::uint8_t> expect(m.node_count(), 0);
        for (std::int32_t i : picked.value())
            expect[static_cast<std::size_t>(i)] = 1;
        for (std::size_t i = 0; i < m.node_count(); ++i) {  // the geometric rule, node by node
            const double* x = &m.rest_positions[3 * i];
            bool in = false;
            if (fs.selection == runtime::Selection::box)
                in = x[0] >= fs.a[0] && x[1] >= fs.a[1] && x[2] >= fs.a[2] && x[0] <= fs.b[0] &&
                     x[1] <= fs.b[1] && x[2] <= fs.b[2];
            else if (fs.selection == runtime::Selection::half_space)
                in =
                    (x[0] - fs.a[0]) * fs.b[0] + (x[1] - fs.a[1]) * fs.b[1] + (x[2] - fs.a[2]) * fs.b[2] <= 0;
            else
                in = i == 7 || i == 3;
            EXPECT_EQ(expect[i], in ? 1 : 0) << "node " << i;
        }
        Scene scene;
        scene.fixed = {fs};
        Simulation sim = std::move(Simulation::create(m, scene)).value();
        EXPECT_TRUE(
            std::equal(expect.begin(), expect.end(), sim.fixed_mask().begin(), sim.fixed_mask().end()));
    }
    runtime::FixedSet bad;
    bad.selection = runtime::Selection::nodes;
    bad.nodes = {static_cast<std::int32_t>(m.node_count())};
    auto r = runtime::select_fixed(m.rest_positions, bad);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::invalid_scene);
    EXPECT_NE(r.error().message.find("out of range"), std::string::npos) << r.error().message;
}

// CHOLMOD is optional (STAB_WITH_CHOLMOD): a scene that names it works with it and gets a clear
// error from create() without it, while the automatic choices run on the dense and CG paths.
TEST(Contracts, CholmodIsNeededOnlyWhereTheSceneNamesIt) {
    const TetMesh mesh = bake::wedge_stack();
    const double dt = 20 * critical_step(mesh, wedge_material);
    const Model constrained = bake_model(mesh, wedge_material, dt, FilterSelection::element_bound);
    ASSERT_GT(constrained.edge_rest.size() + constrained.height_rest.size() + constrained.volume_rest.size(),
              0u);
    bake::Settings s;
    s.material = wedge_material;
    s.dt = dt;
    s.threads = 1;
    s.treatment = Treatment::implicit;
    const Model implicit = bake::bake(mesh, s);
    ASSERT_FALSE(implicit.filtered.empty());

    Scene scene;
    runtime::FixedSet ring;
    ring.selection = runtime::Selection::nodes;
    ring.nodes = {10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21};
    scene.fixed.push_back(ring);
    scene.gravity = {0, 0, -9.81};

    struct Case {
        const char* name;
        const Model* model;
        Scene scene;
        bool needs_cholmod;
    };
    std::vector<Case> cases;
    for (runtime::Factorization f :
         {runtime::Factorization::automatic, runtime::Factorization::dense,
          runtime::Factorization::simplicial, runtime::Factorization::supernodal}) {
        Case c{"projection", &constrained, scene,
               f == runtime::Factorization::simplicial || f == runtime::Factorization::supernodal};
        c.scene.projection.factorization = f;
        c.scene.projection.dense_limit = 0;  // automatic: CHOLMOD when there is one
        cases.push_back(c);
    }
    for (runtime::ImplicitSolver solver : {runtime::ImplicitSolver::automatic, runtime::ImplicitSolver::cg,
                                           runtime::ImplicitSolver::cholmod}) {
        Case c{"implicit", &implicit, scene, solver == runtime::ImplicitSolver::cholmod};
        c.scene.implicit.solver = solver;
        cases.push_back(c);
    }
    for (const Case& c : cases) {
        SCOPED_TRACE(std::string(c.name) + " factorization " +
                     std::to_string(static_cast<int>(c.scene.projection.factorization)) + " solver " +
                     std::to_string(static_cast<int>(c.scene.implicit.solver)));
        auto r = Simulation::create(*c.model, c.scene);
        if (STAB_WITH_CHOLMOD || !c.needs_cholmod) {
            ASSERT_TRUE(r.ok()) << r.error().message;
            const bool automatic_projection =
                c.model == &constrained &&
                c.scene.projection.factorization == runtime::Factorization::automatic;
            EXPECT_EQ(r.value().phases().cholmod,
                      STAB_WITH_CHOLMOD && (c.needs_cholmod || automatic_projection));
            EXPECT_EQ(r.value().advance(20), StepStatus::ok);
        } else {
            ASSERT_FALSE(r.ok());
            EXPECT_EQ(r.error().code, ErrorCode::solver);
            EXPECT_NE(r.error().message.find("STAB_WITH_CHOLMOD=OFF"), std::string::npos)
                << r.error().message;
        }
    }
}

// Reading a Result the wrong way is a caller's bug: it aborts with the error on stderr instead
// of reading memory that holds no value.
TEST(ContractsDeathTest, ResultValueOfAnErrorAborts) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    runtime::Result<int> failed(runtime::Error{ErrorCode::invalid_scene, "dt must be positive"});
    EXPECT_DEATH((void)failed.value(),
                 "value\\(\\) of a failed Result \\(invalid_scene: dt must be positive\\)");
    runtime::Result<int> held(3);
    EXPECT_DEATH((void)held.error(), "error\\(\\) of a Result that holds a value");
    EXPECT_EQ(held.value(), 3);
}
