// SPDX-License-Identifier: MIT
// The certified selection's certificate on the project's sample meshes and on
// ../shared/data/liver_sofa.vtu: an independent, cold-started Lanczos estimate with a
// larger subspace and a tighter tolerance confirms λmax(M⁻¹K') ≤ the limit, fewer elements are
// filtered than by the element bound, and the runtime accepts the model and runs it bounded.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <string>

#include "../support/shared_data.hpp"
#include "bench_core.hpp"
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
};

void check(const Case& c) {
    SCOPED_TRACE(c.file.string());
    TetMesh mesh = mesh::read_mesh(c.file);
    bake::ValidateOptions vo;
    vo.reorient = true;
    bake::validate(mesh, vo);
    std::array<double, 3> lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
    for (const auto& p : mesh.points)
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], p[a]);
            hi[a] = std::max(hi[a], p[a]);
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

    runtime::Scene scene;  // the baked fixed mask
    scene.gravity = {0, 0, -9.81};
    scene.damping = 5;
    auto created = runtime::Simulation::create(m, scene);
    ASSERT_TRUE(created.ok()) << created.error().message;
    runtime::Simulation sim = std::move(created).value();
    EXPECT_TRUE(sim.phases().implicit);
    EXPECT_EQ(sim.advance(1000), runtime::StepStatus::ok);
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
    check({test::shared_data("liver_sofa.vtu"), {1e4, 0.45, 1000}, 10, {0, 0, 0, 0.1, 1, 1}});
}
