// Generators: the shapes we claim.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"
#include "stab/element/element.hpp"

using namespace stab;

namespace {
element::Corners corners(const TetMesh& m, std::size_t t) {
    element::Corners x;
    for (int i = 0; i < 4; ++i)
        for (int d = 0; d < 3; ++d) x(d, i) = m.points[static_cast<std::size_t>(m.tets[t][i])][d];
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
        std::array<std::array<std::int32_t, 3>, 4> f{{{t[1], t[2], t[3]}, {t[0], t[2], t[3]}, {t[0], t[1], t[3]}, {t[0], t[1], t[2]}}};
        for (auto& x : f) std::sort(x.begin(), x.end());
        return f;
    };
    for (const auto& t : m.tets)
        for (const auto& f : faces(t)) ++face_count[f];
    int wedges = 0;
    for (std::size_t t = 0; t < m.tets.size(); ++t) {
        const auto g = element::measure(corners(m, t));
        EXPECT_GT(g.volume, 0);
        const bool has_short_edge = *std::min_element(g.edge_length.begin(), g.edge_length.end()) < 0.1;
        if (!has_short_edge) continue;
        ++wedges;
        EXPECT_NEAR(1.0 / g.edge_ratio, ratio, 0.05 * ratio);
        for (const auto& f : faces(m.tets[t])) EXPECT_EQ(face_count[f], 2) << "wedge " << t << " has a boundary face";
    }
    EXPECT_EQ(wedges, 6);
}
