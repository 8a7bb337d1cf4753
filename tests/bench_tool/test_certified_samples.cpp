// SPDX-License-Identifier: MIT
// The certified selection's certificate on the project's sample meshes and on
// ../shared/data/liver_sofa.vtu: an independent, cold-started Lanczos estimate with a
// larger subspace and a tighter tolerance confirms λmax(M⁻¹K') ≤ the limit, fewer elements are
// filtered than by the element bound, and the runtime accepts the model and runs it bounded,
// hanging under gravity with corotational forces, damped and undamped, while the body stays in
// the range the corotational model describes (almost no element inverted).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <cstdint>
#include <string>
#include <vector>

#include "../support/shared_data.hpp"
#include "bench_core.hpp"
#include "inverted.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/validate.hpp"
#include "stab/mesh/read.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;

struct Case {
    std::filesystem::path file;
    Material material;
    double factor;              // Δt as a multiple of the element-bound critical step
    std::array<double, 6> box;  // fixed nodes: inside this box (relative to the bounding box, 0..1)
    Treatment treatment = Treatment::implicit;
    double hybrid_mass_limit = 0.05;
    double size = 0;                     // m: scale the mesh to this largest extent (0: as it is)
    std::vector<double> dampings = {5};  // 1/s: one run per value
    std::int64_t steps = 1000;
};

void check(const Case& c) {
    SCOPED_TRACE(c.file.string());
    TetMesh mesh = mesh::read_mesh(c.file);
    bake::ValidateOptions vo;
    vo.reorient = true;
    bake::validate(mesh, vo);
    std::array<double, 3> lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    auto bounds = [&] {
        lo = {1e300, 1e300, 1e300};
        hi = {-1e300, -1e300, -1e300};
        for (const auto& p : mesh.points)
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], p[a]);
                hi[a] = std::max(hi[a], p[a]);
            }
    };
    bounds();
    if (c.size > 0) {
        const double scale = c.size / std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]});
        for (auto& p : mesh.points)
            for (int a = 0; a < 3; ++a)
                p[a] *= scale;
        bounds();
    }
    mesh.fixed.assign(mesh.points.size(), 0);
    for (std::size_t i = 0; i < mesh.points.size(); ++i) {
        bool in = true;
        for (int a = 0; a < 3; ++a) {
            const double t = (mesh.points[i][a] - lo[a]) / (hi[a] - lo[a]);
            in = in && t >= c.box[a] && t <= c.box[3 + a];
        }
        mesh.fixed[i] = in ? 1 : 0;
    }
    ASSERT_GT(std::count(mesh.fixed.begin(), mesh.fixed.end(), std::uint8_t{1}), 0);

    bake::Settings s;
    s.material = c.material;
    s.threads = 1;
    s.dt = 1e-12;
    bake::Summary probe;
    bake::bake(mesh, s, &probe);
    s.dt = c.factor * probe.dt_critical_unfiltered;
    s.treatment = c.treatment;
    s.hybrid_mass_limit = c.hybrid_mass_limit;
    s.selection = FilterSelection::certified;
    bake::Summary sum;
    const stab::Model m = bake::bake(mesh, s, &sum);
    EXPECT_GT(sum.candidates, 0u);
    EXPECT_LT(sum.filtered_elements, sum.candidates) << "the certified selection filters fewer";

    bench::LanczosSettings strict;
    strict.subspace = 60;
    strict.tolerance = 1e-12;
    const auto independent = bench::global_lambda_max(m, m.fixed, strict);
    EXPECT_TRUE(independent.converged);
    EXPECT_LE(independent.lambda_max, m.info.omega2_limit) << "certificate: lambda_max(M^-1 K') <= limit";
    EXPECT_NEAR(independent.lambda_max, m.info.certified_lambda, 1e-6 * m.info.certified_lambda);

    for (const double damping : c.dampings) {
        SCOPED_TRACE("damping " + std::to_string(damping));
        runtime::Scene scene;  // the baked fixed mask, corotational forces, the default rotation
        scene.gravity = {0, 0, -9.81};
        scene.damping = damping;
        auto created = runtime::Simulation::create(m, scene);
        ASSERT_TRUE(created.ok()) << created.error().message;
        runtime::Simulation sim = std::move(created).value();
        EXPECT_TRUE(sim.phases().implicit);
        // Sampled every 50 steps: a scene that crushes its body (a 5 m liver as soft as tissue
        // inverts most of its elements under its own weight) is outside the model, and the
        // unfiltered model diverges there too (docs/stability.md, "Inverted elements").
        std::vector<std::uint8_t> inverted;  // ever inverted at a sample (tools::mark_inverted)
        for (std::int64_t done = 0; done < c.steps; done += 50) {
            const runtime::StepStatus status = sim.advance(std::min<std::int64_t>(50, c.steps - done));
            ASSERT_EQ(runtime::step_status_name(status), "ok") << "in steps " << done << " to " << done + 50;
            tools::mark_inverted(sim.positions(), m.tets, inverted);
        }
        EXPECT_LE(static_cast<std::size_t>(std::count(inverted.begin(), inverted.end(), std::uint8_t{1})),
                  mesh.tets.size() / 50)
            << "the scene keeps its body in the model's range";
    }
}

}  // namespace

TEST(CertifiedSamples, WedgeStackCutCubeAndLiver) {
    const std::filesystem::path samples = std::filesystem::path(STAB_SOURCE_DIR) / "samples";
    check({samples / "wedges/wedge_stack.msh", {1e4, 0.3, 0.05}, 5, {0, 0, 0, 1, 1, 0.01}});
    check({samples / "cube/cut_cube.msh", {1e5, 0.3, 1000}, 10, {0, 0, 0.99, 1, 1, 1}});
    check({samples / "liver/liver.msh", {1e4, 0.45, 1000}, 10, {0.4, 0.4, 0.9, 0.6, 0.6, 1}});
}

// The hybrid treatment's model is certified as a whole, also where its raise rounds run out
// (a mass limit of 1 on the liver at 10 and 20 × the element bound: then it must fall back to
// the implicit certified model rather than keep one it never estimated).
TEST(CertifiedSamples, HybridLiver) {
    const std::filesystem::path liver = std::filesystem::path(STAB_SOURCE_DIR) / "samples/liver/liver.msh";
    for (double factor : {10.0, 20.0})
        check({liver, {1e4, 0.45, 1000}, factor, {0.4, 0.4, 0.9, 0.6, 0.6, 1}, Treatment::hybrid, 1.0});
}

TEST(CertifiedSamples, LiverSofa) {
    STAB_REQUIRE_SHARED_DATA("liver_sofa.vtu");
    const auto ext = mesh::supported_mesh_extensions();
    if (std::find(ext.begin(), ext.end(), ".vtu") == ext.end())
        GTEST_SKIP() << "skipped: this build reads no .vtu (VTK off)";
    // Its coordinates span 6.5 units; at a liver's size (0.32 m), hanging from one end, undamped
    // and damped, at 10 and 20 × the element bound (8 s of simulated time at 10 ×).
    for (const double factor : {10.0, 20.0})
        check({.file = test::shared_data("liver_sofa.vtu"),
               .material = {1e4, 0.45, 1000},
               .factor = factor,
               .box = {0, 0, 0, 0.1, 1, 1},
               .size = 0.32,
               .dampings = {0, 2, 5},
               .steps = static_cast<std::int64_t>(30000 / factor)});
}
