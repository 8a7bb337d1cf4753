// SPDX-License-Identifier: MIT
// Generators: the shapes we claim.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <vector>

#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"
#include "stab/core/error.hpp"
#include "stab/element/element.hpp"

using namespace stab;

namespace {
element::Corners corners(const TetMesh& m, std::size_t t) {
    element::Corners x;
    for (int i = 0; i < 4; ++i)
        for (int d = 0; d < 3; ++d)
            x(d, i) = m.points[static_cast<std::size_t>(m.tets[t][i])][d];
    return x;
}
}  // namespace

TEST(Generate, CubeFillsTheCubeWithPositiveCongruentTets) {
    const auto m = bake::cube_mesh(3, 2.0);
    EXPECT_EQ(m.tets.size(), 6u * 27u);
    EXPECT_EQ(m.points.size(), 64u);
    double volume = 0;
    for (std::size_t t = 0; t < m.tets.size(); ++t) {
        const double v = element::signed_volume(corners(m, t));
        EXPECT_GT(v, 0);
        EXPECT_NEAR(v, 8.0 / (6 * 27), 1e-12);
        volume += v;
    }
    EXPECT_NEAR(volume, 8.0, 1e-12);
    auto copy = m;
    EXPECT_NO_THROW(bake::validate(copy));
}

TEST(Generate, BoxCountsAndBounds) {
    const auto m = bake::box_mesh(4, 2, 1, 0.5);
    EXPECT_EQ(m.tets.size(), 48u);
    EXPECT_EQ(m.points.size(), 5u * 3u * 2u);
    EXPECT_DOUBLE_EQ(m.points.back()[0], 2.0);
    EXPECT_DOUBLE_EQ(m.points.back()[2], 0.5);
}

TEST(Generate, WedgeStackHasSixEnclosedWedgesOfTheRequestedRatio) {
    const double ratio = 19.0;
    const auto m = bake::wedge_stack(ratio, 1.0);
    ASSERT_EQ(m.tets.size(), 30u);
    EXPECT_EQ(m.points.size(), 22u);
    auto copy = m;
    EXPECT_NO_THROW(bake::validate(copy));
    // Faces shared by two tets are interior; every face of the wedges must be interior.
    std::map<std::array<std::int32_t, 3>, int> face_count;
    auto faces = [](const std::array<std::int32_t, 4>& t) {
        std::array<std::array<std::int32_t, 3>, 4> f{
            {{t[1], t[2], t[3]}, {t[0], t[2], t[3]}, {t[0], t[1], t[3]}, {t[0], t[1], t[2]}}};
        for (auto& x : f)
            std::sort(x.begin(), x.end());
        return f;
    };
    for (const auto& t : m.tets)
        for (const auto& f : faces(t))
            ++face_count[f];
    int wedges = 0;
    for (std::size_t t = 0; t < m.tets.size(); ++t) {
        const auto g = element::measure(corners(m, t));
        EXPECT_GT(g.volume, 0);
        const bool has_short_edge = *std::min_element(g.edge_length.begin(), g.edge_length.end()) < 0.1;
        if (!has_short_edge)
            continue;
        ++wedges;
        EXPECT_NEAR(1.0 / g.edge_ratio, ratio, 0.05 * ratio);
        for (const auto& f : faces(m.tets[t]))
            EXPECT_EQ(face_count[f], 2) << "wedge " << t << " has a boundary face";
    }
    EXPECT_EQ(wedges, 6);
}

namespace {
std::array<std::array<std::int32_t, 3>, 4> sorted_faces(const std::array<std::int32_t, 4>& t) {
    std::array<std::array<std::int32_t, 3>, 4> f{
        {{t[1], t[2], t[3]}, {t[0], t[2], t[3]}, {t[0], t[1], t[3]}, {t[0], t[1], t[2]}}};
    for (auto& x : f)
        std::sort(x.begin(), x.end());
    return f;
}

double triangle_area(const TetMesh& m, const std::array<std::int32_t, 3>& f) {
    const auto& a = m.points[static_cast<std::size_t>(f[0])];
    const auto& b = m.points[static_cast<std::size_t>(f[1])];
    const auto& c = m.points[static_cast<std::size_t>(f[2])];
    const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const double v[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    return 0.5 * std::hypot(u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]);
}

// Every claim of cut_cube_mesh on one mesh: volume, orientation, validity, conformity.
void expect_cut_cube(const TetMesh& m, double size) {
    double volume = 0;
    for (std::size_t t = 0; t < m.tets.size(); ++t) {
        const double v = element::signed_volume(corners(m, t));
        EXPECT_GT(v, 0) << "tet " << t;
        volume += v;
    }
    EXPECT_NEAR(volume, size * size * size, 1e-12 * size * size * size);
    auto copy = m;
    EXPECT_NO_THROW(bake::validate(copy));
    std::map<std::array<std::int32_t, 3>, int> face_count;
    for (const auto& t : m.tets)
        for (const auto& f : sorted_faces(t))
            ++face_count[f];
    double boundary = 0;
    for (const auto& [f, count] : face_count) {
        EXPECT_LE(count, 2);
        if (count == 1)
            boundary += triangle_area(m, f);
    }
    EXPECT_NEAR(boundary, 6 * size * size, 1e-12 * 6 * size * size);
}
}  // namespace

TEST(Generate, CutCubeIsAConformingFilledCubeWithIllShapedTets) {
    const auto m = bake::cut_cube_mesh(6, 1.0);
    EXPECT_GT(m.tets.size(), 6u * 6 * 6 * 6);
    expect_cut_cube(m, 1.0);
    // The cut makes ill-shaped elements: the bake's classification against the typical edge
    // (median of the mean edge lengths) finds some, and some dihedral angle is below 20°.
    std::vector<element::Geometry> g;
    std::vector<double> mean_edge;
    for (std::size_t t = 0; t < m.tets.size(); ++t) {
        g.push_back(element::measure(corners(m, t)));
        double s = 0;
        for (double e : g.back().edge_length)
            s += e;
        mean_edge.push_back(s / 6);
    }
    std::nth_element(mean_edge.begin(), mean_edge.begin() + static_cast<std::ptrdiff_t>(mean_edge.size() / 2),
                     mean_edge.end());
    const double typical = mean_edge[mean_edge.size() / 2];
    int ill = 0;
    double min_dihedral = 180;
    for (const auto& x : g) {
        if (element::classify(x, typical) != ShapeClass::well_shaped)
            ++ill;
        min_dihedral = std::min(min_dihedral, x.min_dihedral * 180 / std::numbers::pi);
    }
    EXPECT_GT(ill, 0);
    EXPECT_LT(min_dihedral, 20.0);
}

TEST(Generate, CutCubeThroughNodesAndAtOtherSizes) {
    // A plane through a node layer (every crossed tet has corners on the plane: the snap and
    // the smaller splits), a plane through an edge diagonal, and a tilted one at another size.
    const auto layer = bake::cut_cube_mesh(4, 1.0, {0, 0, 1, 0.5 + 1e-12});
    EXPECT_EQ(layer.tets.size(), 6u * 4 * 4 * 4);  // every node of the layer snaps: nothing to split
    EXPECT_EQ(layer.points.size(), 5u * 5 * 5);
    expect_cut_cube(layer, 1.0);
    const auto diagonal = bake::cut_cube_mesh(4, 1.0, {1, 1, 0, 1.0});
    EXPECT_GT(diagonal.tets.size(), 6u * 4 * 4 * 4);
    expect_cut_cube(diagonal, 1.0);
    expect_cut_cube(bake::cut_cube_mesh(5, 2.5, {0.3, -0.2, 1, 1.1}), 2.5);
    expect_cut_cube(bake::cut_cube_mesh(3, 1.0, {1, 2, 3, 2.9}), 1.0);
    EXPECT_THROW(bake::cut_cube_mesh(3, 1.0, {0, 0, 0, 1}), Exception);
}
