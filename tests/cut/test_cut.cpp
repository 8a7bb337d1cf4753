// SPDX-License-Identifier: MIT
// The runtime cut (docs/cutting.md): mass and volume conserved to
// rounding, no element spanning both sides and the parts separated, cuts through a vertex,
// along a face and along an edge, every element within the bound at the unchanged Δt (the
// re-bake equals a fresh bake of the cut mesh), 10⁴ stable steps after cuts that make slivers,
// partial cuts that stay conforming, and a blade path.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <map>
#include <numeric>
#include <vector>

#include <Eigen/Eigenvalues>
#include <gtest/gtest.h>

#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/element/element.hpp"
#include "stab/runtime/simulation.hpp"

namespace {

using namespace stab;
using runtime::CutPlane;
using runtime::CutTriangle;
using runtime::Scene;
using runtime::Simulation;
using runtime::StepStatus;

const Material material{1e5, 0.3, 1000};

// A cube of n³ Kuhn cells (edge 1 m) baked at 0.3 of its critical step: nothing filtered
// before a cut, so whatever is filtered afterwards was made by the cut (pieces smaller than
// about a third of a cell).
stab::Model cube_model(int n, bake::Summary* summary = nullptr,
                       Treatment treatment = Treatment::class_constraints) {
    bake::Settings s;
    s.treatment = treatment;
    s.material = material;
    s.threads = 1;
    s.dt = 1e-9;
    bake::Summary probe;
    (void)bake::bake(bake::cube_mesh(n), s, &probe);
    s.dt = 0.3 * probe.dt_critical_unfiltered;
    stab::Model m = bake::bake(bake::cube_mesh(n), s, summary);
    EXPECT_TRUE(m.filtered.empty());
    return m;
}

Simulation make(stab::Model model, Scene scene = {}) {
    auto r = Simulation::create(std::move(model), scene);
    EXPECT_TRUE(r.ok()) << r.error().message;
    return std::move(r).value();
}

element::Corners corners(const stab::Model& m, std::size_t t) {
    element::Corners c;
    for (int k = 0; k < 4; ++k)
        for (int a = 0; a < 3; ++a)
            c(a, k) =
                m.rest_positions[3 * static_cast<std::size_t>(m.tets[4 * t + static_cast<std::size_t>(k)]) +
                                 static_cast<std::size_t>(a)];
    return c;
}

double total_volume(const stab::Model& m) {
    double v = 0;
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        v += element::signed_volume(corners(m, t));
    return v;
}

double total_mass(const stab::Model& m) {
    return std::accumulate(m.node_mass.begin(), m.node_mass.end(), 0.0);
}

std::array<std::int32_t, 3> sorted_face(const std::int32_t* t, int f) {
    std::array<std::int32_t, 3> k{t[element::face_corners[f][0]], t[element::face_corners[f][1]],
                                  t[element::face_corners[f][2]]};
    std::sort(k.begin(), k.end());
    return k;
}

// Connected parts: tets joined through shared faces.
int parts(const stab::Model& m) {
    std::vector<std::size_t> root(m.tet_count());
    std::iota(root.begin(), root.end(), 0);
    auto find = [&](std::size_t i) {
        while (root[i] != i)
            i = root[i] = root[root[i]];
        return i;
    };
    std::map<std::array<std::int32_t, 3>, std::size_t> first;
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        for (int f = 0; f < 4; ++f) {
            const auto key = sorted_face(&m.tets[4 * t], f);
            auto [it, added] = first.try_emplace(key, t);
            if (!added)
                root[find(t)] = find(it->second);
        }
    int count = 0;
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        count += find(t) == t;
    return count;
}

// Every face is shared by at most two tets, and the boundary's area is `area` (conforming,
// no hanging nodes: a hanging node leaves boundary faces inside the body).
void expect_conforming(const stab::Model& m, double area) {
    std::map<std::array<std::int32_t, 3>, int> count;
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        for (int f = 0; f < 4; ++f)
            ++count[sorted_face(&m.tets[4 * t], f)];
    double boundary = 0;
    for (const auto& [f, c] : count) {
        ASSERT_LE(c, 2);
        if (c == 1) {
            Eigen::Vector3d p[3];
            for (int k = 0; k < 3; ++k)
                p[k] = Eigen::Vector3d(
                    m.rest_positions[3 * static_cast<std::size_t>(f[static_cast<std::size_t>(k)])],
                    m.rest_positions[3 * static_cast<std::size_t>(f[static_cast<std::size_t>(k)]) + 1],
                    m.rest_positions[3 * static_cast<std::size_t>(f[static_cast<std::size_t>(k)]) + 2]);
            boundary += 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
        }
    }
    EXPECT_NEAR(boundary, area, 1e-9 * area);
}

// Largest side on each side of the plane: no tet has corners beyond `tolerance` on both.
void expect_one_sided(const stab::Model& m, const CutPlane& p, double tolerance) {
    const double len =
        std::sqrt(p.normal[0] * p.normal[0] + p.normal[1] * p.normal[1] + p.normal[2] * p.normal[2]);
    for (std::size_t t = 0; t < m.tet_count(); ++t) {
        bool pos = false, neg = false;
        for (int k = 0; k < 4; ++k) {
            const double* x =
                &m.rest_positions[3 * static_cast<std::size_t>(m.tets[4 * t + static_cast<std::size_t>(k)])];
            const double d = (p.normal[0] * x[0] + p.normal[1] * x[1] + p.normal[2] * x[2] - p.offset) / len;
            pos = pos || d > tolerance;
            neg = neg || d < -tolerance;
        }
        ASSERT_FALSE(pos && neg) << "tet " << t << " spans the cut";
    }
}

// Every element is bounded at the unchanged Δt: unfiltered ones below the clamp limit with a
// bound equal to the kernel's, filtered ones clamped (λmax(K'e)/me at the limit).
void expect_within_bound(const Simulation& sim) {
    const stab::Model& m = sim.model();
    const double limit = m.info.omega2_limit;
    std::vector<std::int64_t> slot(m.tet_count(), -1);
    for (std::size_t i = 0; i < m.filtered.size(); ++i)
        slot[static_cast<std::size_t>(m.filtered[i])] = static_cast<std::int64_t>(i);
    ASSERT_TRUE(std::is_sorted(m.filtered.begin(), m.filtered.end()));
    for (std::size_t t = 0; t < m.tet_count(); ++t) {
        const element::Corners x = corners(m, t);
        const double v = element::signed_volume(x);
        ASSERT_GT(v, 0) << "tet " << t;
        const double w2 = element::omega2_bound(x, m.info.material);
        ASSERT_NEAR(m.omega2[t], w2, 1e-9 * w2) << "tet " << t;
        if (slot[t] < 0) {
            ASSERT_LE(m.omega2[t], limit) << "unfiltered tet " << t;
            ASSERT_EQ(m.filtered_modes[t], 0);
        } else {
            Eigen::Map<const Eigen::Matrix<double, 12, 12, Eigen::RowMajor>> k(
                &m.filtered_stiffness[144 * static_cast<std::size_t>(slot[t])]);
            const double me = element::corner_mass(v, m.info.material.density);
            const double lmax =
                Eigen::SelfAdjointEigenSolver<element::Mat12>(element::Mat12(k), Eigen::EigenvaluesOnly)
                    .eigenvalues()
                    .maxCoeff();
            ASSERT_LE(lmax / me, limit * (1 + 1e-8)) << "filtered tet " << t;
            ASSERT_GT(m.omega2[t], limit);
            ASSERT_GE(m.filtered_modes[t], 1);
        }
    }
    EXPECT_LE(std::sqrt(std::max(limit, 0.0)) * sim.dt(), sim.stability_radius());
}

TEST(Cut, AlongAFaceLayerSeparatesWithoutNewElements) {
    const int n = 4;
    Simulation sim = make(cube_model(n));
    const double mass = total_mass(sim.model()), volume = total_volume(sim.model());
    // The node layer z = 0.5 (and 1e-9 m beside it: snapped onto it).
    for (double offset : {0.5, 0.5 + 1e-9}) {
        Simulation s = make(sim.model());
        auto r = s.cut(CutPlane{.normal = {0, 0, 1}, .offset = offset});
        ASSERT_TRUE(r.ok()) << r.error().message;
        EXPECT_EQ(r.value().new_elements, 0u);
        EXPECT_EQ(r.value().edge_nodes, 0u);
        EXPECT_EQ(r.value().separated_faces, 2u * n * n);
        EXPECT_EQ(r.value().duplicated_nodes, static_cast<std::size_t>((n + 1) * (n + 1)));
        EXPECT_EQ(s.tet_count(), 6u * n * n * n);
        EXPECT_EQ(parts(s.model()), 2);
        EXPECT_NEAR(total_mass(s.model()), mass, 1e-12 * mass);
        EXPECT_NEAR(total_volume(s.model()), volume, 1e-12 * volume);
        expect_conforming(s.model(), 8.0);  // two halves: 6 + 2 faces of area 1
        expect_within_bound(s);
    }
}

TEST(Cut, AlongAnEdgeAndThroughAVertex) {
    const int n = 4;
    const stab::Model base = cube_model(n);
    const double mass = total_mass(base), volume = total_volume(base);
    // x = y is a union of Kuhn faces (every cell on it has its main diagonal there): a face
    // cut, nothing to split.
    {
        Simulation s = make(base);
        auto r = s.cut(CutPlane{.normal = {1, -1, 0}, .offset = 0});
        ASSERT_TRUE(r.ok()) << r.error().message;
        EXPECT_EQ(r.value().new_elements, 0u);
        EXPECT_EQ(parts(s.model()), 2);
        expect_conforming(s.model(), 6.0 + 2 * std::sqrt(2.0));
    }
    // x + y = 0.5 holds the vertical edges at (0.25, 0.25), (0.5, 0), (0, 0.5): the tets
    // around them with one corner on each side are split in two through the edge; the
    // others the plane crosses are split too.
    {
        Simulation s = make(base);
        const CutPlane p{.normal = {1, 1, 0}, .offset = 0.5};
        auto r = s.cut(p);
        ASSERT_TRUE(r.ok()) << r.error().message;
        EXPECT_GT(r.value().crossed_elements, 0u);
        EXPECT_EQ(parts(s.model()), 2);
        expect_one_sided(s.model(), p, 0);
        EXPECT_NEAR(total_mass(s.model()), mass, 1e-12 * mass);
        EXPECT_NEAR(total_volume(s.model()), volume, 1e-12 * volume);
        // The two parts: the cube's 6 m² and both sides of the cut, 0.5·√2 m wide, 1 m high.
        expect_conforming(s.model(), 6.0 + 2 * 0.5 * std::sqrt(2.0));
        expect_within_bound(s);
    }
    // A plane through the centre node only (irrational-looking normal): the tets around it
    // have one corner on the plane.
    {
        Simulation s = make(base);
        const CutPlane p{.normal = {1, std::sqrt(2.0), std::numbers::pi},
                         .offset = 0.5 * (1 + std::sqrt(2.0) + std::numbers::pi)};
        auto r = s.cut(p);
        ASSERT_TRUE(r.ok()) << r.error().message;
        EXPECT_GE(r.value().duplicated_nodes, r.value().edge_nodes + 1);  // the centre node too
        EXPECT_EQ(parts(s.model()), 2);
        expect_one_sided(s.model(), p, 1e-3 * 0.25);
        EXPECT_NEAR(total_mass(s.model()), mass, 1e-12 * mass);
        EXPECT_NEAR(total_volume(s.model()), volume, 1e-12 * volume);
        expect_within_bound(s);
        EXPECT_EQ(r.value().rebaked_elements, r.value().crossed_elements + r.value().new_elements);
    }
}

TEST(Cut, TiltedCutMakesSliversFiltersThemAndKeepsTheStep) {
    const int n = 3;  // small enough for 10⁴ steps in a second or so
    Scene scene;
    scene.gravity = {0, 0, -9.81};
    scene.damping = 2;
    scene.fixed.push_back({.selection = runtime::Selection::box,
                           .a = {-1, -1, 0.999},
                           .b = {2, 2, 1.001},
                           .nodes = {},
                           .path = {}});
    Simulation sim = make(cube_model(n), scene);
    const double dt = sim.dt(), mass = total_mass(sim.model()), volume = total_volume(sim.model());
    ASSERT_EQ(sim.advance(100), StepStatus::ok);
    // The cut cube's plane: passes within 3e-4 m of nodes (slivers of relative height ~1e-3).
    const auto& pl = bake::default_cut_plane;
    const CutPlane p{.normal = {pl[0], pl[1], pl[2]}, .offset = pl[3]};
    auto r = sim.cut(p);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_GT(r.value().newly_filtered, 0u);
    EXPECT_GT(r.value().constraints, 0u);
    EXPECT_TRUE(r.value().treatment_rebuilt);
    EXPECT_EQ(sim.dt(), dt);
    EXPECT_EQ(parts(sim.model()), 2);
    expect_one_sided(sim.model(), p, 1e-3 / n);
    EXPECT_NEAR(total_mass(sim.model()), mass, 1e-12 * mass);
    EXPECT_NEAR(total_volume(sim.model()), volume, 1e-12 * volume);
    expect_within_bound(sim);
    // The unfiltered bound of the cut mesh would need a much smaller step.
    double worst = 0;
    for (double w : sim.model().omega2)
        worst = std::max(worst, w);
    EXPECT_GT(std::sqrt(worst) * dt, 2.0);
    // 10⁴ stable steps: the lower half falls away, the upper half hangs.
    StepStatus st = StepStatus::ok;
    for (int i = 0; i < 10000 && !runtime::is_failure(st); ++i)
        st = sim.step();
    EXPECT_FALSE(runtime::is_failure(st)) << runtime::step_status_name(st);
    const auto x = sim.positions();
    double top_lowest = 1e9, bottom_highest = -1e9;
    const auto& rest = sim.model().rest_positions;
    for (std::size_t i = 0; i < sim.node_count(); ++i) {
        ASSERT_TRUE(std::isfinite(x[3 * i + 2]));
        const double d = p.normal[0] * rest[3 * i] + p.normal[1] * rest[3 * i + 1] +
                         p.normal[2] * rest[3 * i + 2] - p.offset;
        if (d > 1e-9)
            top_lowest = std::min(top_lowest, x[3 * i + 2] - rest[3 * i + 2]);
        if (d < -1e-9)
            bottom_highest = std::max(bottom_highest, x[3 * i + 2] - rest[3 * i + 2]);
    }
    // After 10⁴ steps (≥ 1 s) of free fall the lower part dropped metres; the top sags little.
    EXPECT_LT(bottom_highest, -1.0);
    EXPECT_GT(top_lowest, -0.2);
}

// Whichever treatment the model was baked for is rebuilt after the cut (build_treatment):
// the implicit removed stiffness and the modal constraints keep the step stable too.
TEST(Cut, EveryTreatmentIsRebuiltAfterTheCut) {
    for (Treatment t : {Treatment::implicit, Treatment::modal_constraints}) {
        Scene scene;
        scene.gravity = {0, 0, -9.81};
        scene.damping = 2;
        scene.fixed.push_back({.selection = runtime::Selection::box,
                               .a = {-1, -1, 0.999},
                               .b = {2, 2, 1.001},
                               .nodes = {},
                               .path = {}});
        Simulation sim = make(cube_model(3, nullptr, t), scene);
        const auto& pl = bake::default_cut_plane;
        auto r = sim.cut(CutPlane{.normal = {pl[0], pl[1], pl[2]}, .offset = pl[3]});
        ASSERT_TRUE(r.ok()) << r.error().message;
        ASSERT_GT(r.value().newly_filtered, 0u);
        EXPECT_TRUE(r.value().treatment_rebuilt);
        if (t == Treatment::implicit) {
            EXPECT_TRUE(sim.phases().implicit);
        }
        if (t == Treatment::modal_constraints) {
            EXPECT_TRUE(sim.phases().projection);
            // One modal constraint per clamped mode of every filtered element, element order.
            std::size_t modes = 0;
            for (std::int32_t e : sim.model().filtered)
                modes += sim.model().filtered_modes[static_cast<std::size_t>(e)];
            EXPECT_EQ(sim.model().modal_element.size(), modes);
            EXPECT_TRUE(std::is_sorted(sim.model().modal_element.begin(), sim.model().modal_element.end()));
        }
        expect_within_bound(sim);
        StepStatus st = StepStatus::ok;
        for (int i = 0; i < 2000 && !runtime::is_failure(st); ++i)
            st = sim.step();
        EXPECT_FALSE(runtime::is_failure(st)) << treatment_name(t) << ": " << runtime::step_status_name(st);
    }
}

// With the implicit treatment the force pass computes a filtered element's K u from its rest
// geometry (FilteredElements::elastic_stiffness), for the elements a cut made filtered too: after
// the cut, the linear forces at displaced positions are −Σ Ke (x − X) assembled from
// element::stiffness over the cut mesh, to rounding.
TEST(Cut, ImplicitForcesAfterTheCutAreTheElasticOnes) {
    Scene scene;
    scene.corotational = false;
    Simulation sim = make(cube_model(3, nullptr, Treatment::implicit), scene);
    const auto& pl = bake::default_cut_plane;
    auto r = sim.cut(CutPlane{.normal = {pl[0], pl[1], pl[2]}, .offset = pl[3]});
    ASSERT_TRUE(r.ok()) << r.error().message;
    ASSERT_GT(r.value().newly_filtered, 0u);
    ASSERT_TRUE(sim.phases().implicit);
    const stab::Model& m = sim.model();
    std::vector<double> x(m.rest_positions);
    for (std::size_t q = 0; q < x.size(); ++q)
        x[q] += 1e-3 * std::sin(1.7 * static_cast<double>(q) + 0.3);
    ASSERT_TRUE(sim.set_positions(x));
    std::vector<double> f(x.size()), expected(x.size(), 0.0);
    ASSERT_TRUE(sim.internal_forces(f));
    for (std::size_t t = 0; t < m.tet_count(); ++t) {
        const element::Mat12 k = element::stiffness(corners(m, t), material);
        Eigen::Matrix<double, 12, 1> u;
        for (int c = 0; c < 4; ++c)
            for (int a = 0; a < 3; ++a) {
                const auto q = 3 * static_cast<std::size_t>(m.tets[4 * t + static_cast<std::size_t>(c)]) +
                               static_cast<std::size_t>(a);
                u(3 * c + a) = x[q] - m.rest_positions[q];
            }
        const Eigen::Matrix<double, 12, 1> g = k * u;
        for (int c = 0; c < 4; ++c)
            for (int a = 0; a < 3; ++a)
                expected[3 * static_cast<std::size_t>(m.tets[4 * t + static_cast<std::size_t>(c)]) +
                         static_cast<std::size_t>(a)] -= g(3 * c + a);
    }
    double worst = 0, scale = 0;
    for (std::size_t q = 0; q < f.size(); ++q) {
        worst = std::max(worst, std::abs(f[q] - expected[q]));
        scale = std::max(scale, std::abs(expected[q]));
    }
    EXPECT_LT(worst, 1e-10 * scale) << "largest force " << scale;
}

TEST(Cut, BoundedCutStaysConformingAndConnected) {
    const int n = 6;
    Simulation sim = make(cube_model(n));
    const double mass = total_mass(sim.model()), volume = total_volume(sim.model());
    // Cut only x < 0.6: a hinge is left where x > 0.6.
    CutPlane p{.normal = {0.02, 0.03, 1},
               .offset = 0.52,
               .bounded = true,
               .box_min = {-1, -1, -1},
               .box_max = {0.6, 2, 2}};
    auto r = sim.cut(p);
    ASSERT_TRUE(r.ok()) << r.error().message;
    EXPECT_GT(r.value().separated_faces, 0u);
    EXPECT_EQ(parts(sim.model()), 1);
    EXPECT_NEAR(total_mass(sim.model()), mass, 1e-12 * mass);
    EXPECT_NEAR(total_volume(sim.model()), volume, 1e-12 * volume);
    expect_within_bound(sim);
    // The cut faces became boundary: more boundary than the cube's 6 m², conforming elsewhere.
    std::map<std::array<std::int32_t, 3>, int> count;
    const auto& m = sim.model();
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        for (int f = 0; f < 4; ++f)
            ++count[sorted_face(&m.tets[4 * t], f)];
    for (const auto& [f, c] : count)
        ASSERT_LE(c, 2);
    // The same cut unbounded separates.
    Simulation full = make(cube_model(n));
    p.bounded = false;
    ASSERT_TRUE(full.cut(p).ok());
    EXPECT_EQ(parts(full.model()), 2);
}

TEST(Cut, RebakeEqualsAFreshBakeOfTheCutMesh) {
    bake::Summary summary;
    Simulation sim = make(cube_model(5, &summary));
    const auto& pl = bake::default_cut_plane;
    ASSERT_TRUE(sim.cut(CutPlane{.normal = {pl[0], pl[1], pl[2]}, .offset = pl[3]}).ok());
    const stab::Model& m = sim.model();
    TetMesh mesh;
    for (std::size_t i = 0; i < m.node_count(); ++i)
        mesh.points.push_back(
            {m.rest_positions[3 * i], m.rest_positions[3 * i + 1], m.rest_positions[3 * i + 2]});
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        mesh.tets.push_back({m.tets[4 * t], m.tets[4 * t + 1], m.tets[4 * t + 2], m.tets[4 * t + 3]});
    bake::Settings s;
    s.material = material;
    s.threads = 1;
    s.dt = summary.dt;
    const stab::Model fresh = bake::bake(mesh, s);
    ASSERT_EQ(fresh.filtered, m.filtered);
    for (std::size_t t = 0; t < m.tet_count(); ++t)
        ASSERT_NEAR(fresh.omega2[t], m.omega2[t], 1e-12 * m.omega2[t]);
    for (std::size_t k = 0; k < m.filtered_stiffness.size(); ++k)
        ASSERT_NEAR(fresh.filtered_stiffness[k], m.filtered_stiffness[k], 1e-9 * material.young_modulus);
    for (std::size_t i = 0; i < m.node_count(); ++i)
        ASSERT_NEAR(fresh.node_mass[i], m.node_mass[i], 1e-12 * fresh.node_mass[i]);
}

TEST(Cut, BladePathCutsDuringTheRunAndStaysStable) {
    const int n = 4;
    Scene scene;
    scene.gravity = {0, 0, -9.81};
    scene.damping = 2;
    scene.fixed.push_back({.selection = runtime::Selection::box,
                           .a = {-1, -1, 0.999},
                           .b = {2, 2, 1.001},
                           .nodes = {},
                           .path = {}});
    // A vertical blade entering at x = 0 and sweeping through the whole cube along x, slightly
    // tilted, between t = 0.01 s and 0.05 s in 8 samples: it cuts the cube into two halves.
    for (int k = 0; k <= 8; ++k) {
        const double x = -0.1 + 1.2 * k / 8.0;
        scene.blade.push_back({.time = 0.01 + 0.005 * k, .a = {x, 0.47, -0.1}, .b = {x + 0.01, 0.53, 1.1}});
    }
    Simulation sim = make(cube_model(n), scene);
    const double mass = total_mass(sim.model());
    StepStatus st = StepStatus::ok;
    for (int i = 0; i < 3000 && !runtime::is_failure(st); ++i)
        st = sim.step();
    EXPECT_FALSE(runtime::is_failure(st)) << runtime::step_status_name(st);
    EXPECT_EQ(sim.cut_reports().size(), 16u);
    EXPECT_EQ(parts(sim.model()), 2);
    EXPECT_NEAR(total_mass(sim.model()), mass, 1e-12 * mass);
    expect_within_bound(sim);
}

TEST(Cut, BadCutsAreRefusedWithAMessage) {
    Simulation sim = make(cube_model(2));
    auto r = sim.cut(CutPlane{.normal = {0, 0, 0}, .offset = 1});
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, runtime::ErrorCode::invalid_scene);
    EXPECT_NE(r.error().message.find("normal"), std::string::npos);
    auto t = sim.cut(CutTriangle{.a = {0, 0, 0}, .b = {1, 1, 1}, .c = {2, 2, 2}});
    ASSERT_FALSE(t.ok());
    EXPECT_NE(t.error().message.find("degenerate"), std::string::npos);
    Scene bad;
    bad.cut.snap = 0.5;
    auto c = Simulation::create(cube_model(2), bad);
    ASSERT_FALSE(c.ok());
    EXPECT_NE(c.error().message.find("cut.snap"), std::string::npos);
    // A plane that misses the body changes nothing.
    auto miss = sim.cut(CutPlane{.normal = {0, 0, 1}, .offset = 5});
    ASSERT_TRUE(miss.ok());
    EXPECT_EQ(miss.value().crossed_elements, 0u);
    EXPECT_EQ(sim.tet_count(), 48u);
}

}  // namespace
