// SPDX-License-Identifier: MIT
// Validation: every kind of bad mesh is refused with a message that names the file, the index
// and the problem; warnings for what does not break the simulation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"
#include "stab/core/error.hpp"

using namespace stab;

namespace {

TetMesh unit_tet() {
    TetMesh m;
    m.source = "unit.vtu";
    m.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    m.tets = {{0, 1, 2, 3}};
    return m;
}

std::string error_of(TetMesh m, bake::ValidateOptions o = {}) {
    try {
        bake::validate(m, o);
    } catch (const Exception& e) {
        return e.what();
    }
    return {};
}

}  // namespace

TEST(Validate, AcceptsGoodMeshes) {
    auto m = bake::cube_mesh(3);
    const auto r = bake::validate(m);
    EXPECT_TRUE(r.warnings.empty());
    EXPECT_EQ(r.reoriented, 0u);
    auto w = bake::wedge_stack();
    EXPECT_NO_THROW(bake::validate(w));
}

TEST(Validate, EmptyMesh) {
    TetMesh m;
    m.source = "empty.vtu";
    const auto e = error_of(m);
    EXPECT_NE(e.find("empty.vtu"), std::string::npos) << e;
    EXPECT_NE(e.find("empty"), std::string::npos) << e;
    auto p = unit_tet();
    p.tets.clear();
    EXPECT_NE(error_of(p).find("0 tetrahedra"), std::string::npos);
}

TEST(Validate, NonFiniteCoordinate) {
    for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
        auto m = unit_tet();
        m.points[2][1] = bad;
        const auto e = error_of(m);
        EXPECT_NE(e.find("unit.vtu"), std::string::npos) << e;
        EXPECT_NE(e.find("point 2"), std::string::npos) << e;
        EXPECT_NE(e.find("non-finite"), std::string::npos) << e;
    }
}

TEST(Validate, IndexOutOfRange) {
    for (std::int32_t bad : {4, -1, 1 << 30}) {
        auto m = unit_tet();
        m.tets[0][3] = bad;
        const auto e = error_of(m);
        EXPECT_NE(e.find("tet 0"), std::string::npos) << e;
        EXPECT_NE(e.find("out of range"), std::string::npos) << e;
    }
}

TEST(Validate, RepeatedVertex) {
    auto m = unit_tet();
    m.tets[0] = {0, 1, 1, 3};
    const auto e = error_of(m);
    EXPECT_NE(e.find("tet 0"), std::string::npos) << e;
    EXPECT_NE(e.find("repeat"), std::string::npos) << e;
}

TEST(Validate, ZeroAndNearZeroVolume) {
    auto flat = unit_tet();
    flat.points[3] = {0.3, 0.3, 0};
    auto e = error_of(flat);
    EXPECT_NE(e.find("tet 0"), std::string::npos) << e;
    EXPECT_NE(e.find("flat"), std::string::npos) << e;

    auto thin = unit_tet();
    thin.points[3] = {0.3, 0.3, 1e-15};
    e = error_of(thin);
    EXPECT_NE(e.find("near-zero volume"), std::string::npos) << e;

    // Just above the documented threshold: accepted.
    auto ok = unit_tet();
    ok.points[3] = {0.3, 0.3, 1e-11};
    EXPECT_EQ(error_of(ok), "");
}

TEST(Validate, ExactPredicateDecidesWhereFloatingPointCannot) {
    // Points exactly on the plane x + y + z = 1 (coordinates are multiples of 2^-40, so the
    // third is exact), but whose products need more than 53 bits: the rounded determinant is
    // not reliable; the predicate must still call the tet flat.
    std::uint64_t seed = 12345;
    auto next = [&] {
        seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
        return static_cast<double>(seed >> 25) * 0x1p-40;  // 39 random bits in [0, 0.5)
    };
    int flagged = 0;
    for (int trial = 0; trial < 20; ++trial) {
        auto m = unit_tet();
        for (auto& p : m.points) {
            p[0] = next();
            p[1] = next();
            p[2] = 1.0 - p[0] - p[1];
        }
        const auto e = error_of(m);
        EXPECT_NE(e.find("tet 0"), std::string::npos) << e;
        flagged += e.find("flat") != std::string::npos;
    }
    EXPECT_EQ(flagged, 20);
}

TEST(Validate, InvertedIsAnErrorUnlessReoriented) {
    auto m = unit_tet();
    m.tets[0] = {0, 2, 1, 3};
    const auto e = error_of(m);
    EXPECT_NE(e.find("inverted"), std::string::npos) << e;
    EXPECT_NE(e.find("--reorient"), std::string::npos) << e;
    bake::ValidateOptions o;
    o.reorient = true;
    const auto r = bake::validate(m, o);
    EXPECT_EQ(r.reoriented, 1u);
    EXPECT_EQ(error_of(m), "");  // now positive
}

TEST(Validate, DuplicatePointsThatCrackTheMeshAreErrors) {
    // Two tets sharing a face, but the second uses a copy of one shared point: cracked.
    TetMesh m;
    m.source = "cracked.msh";
    m.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, -1}, {1, 0, 0}};
    m.tets = {{0, 1, 2, 3}, {0, 2, 5, 4}};
    const auto e = error_of(m);
    EXPECT_NE(e.find("cracked"), std::string::npos) << e;
    EXPECT_NE(e.find("points 1 5"), std::string::npos) << e;
}

// A tet glued to the rest by a vertex or an edge, not a face, is a mechanism: a warning naming it.
TEST(Validate, TetsThatTouchTheRestOnlyAtAVertexOrAnEdgeAreWarnings) {
    TetMesh m = bake::cube_mesh(1);
    m.source = "hanging.msh";
    const auto corner = static_cast<std::int32_t>(m.tets[0][0]);
    const auto c = m.points[static_cast<std::size_t>(corner)];  // a copy: the pushes below reallocate
    const auto base = static_cast<std::int32_t>(m.points.size());
    for (const std::array<double, 3> d : {std::array<double, 3>{-0.1, 0, 0}, {0, -0.1, 0}, {0, 0, -0.1}})
        m.points.push_back({c[0] + d[0], c[1] + d[1], c[2] + d[2]});
    m.tets.push_back({corner, base + 2, base + 1, base});  // hangs by the cube's corner
    bake::ValidateOptions o;
    o.reorient = true;  // whichever orientation the corners above give
    auto r = bake::validate(m, o);
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_NE(r.warnings[0].find("hanging.msh: 1 tetrahedra share no face"), std::string::npos)
        << r.warnings[0];
    EXPECT_NE(r.warnings[0].find("tet " + std::to_string(m.tets.size() - 1)), std::string::npos)
        << r.warnings[0];
    // Sharing a face is the normal case; a tet on its own is a body of its own: neither warns.
    auto cube = bake::cube_mesh(2);
    EXPECT_TRUE(bake::validate(cube).warnings.empty());
    auto single = unit_tet();
    EXPECT_TRUE(bake::validate(single).warnings.empty());
}

TEST(Validate, UnusedDuplicateAndUnreferencedPointsAreWarnings) {
    auto m = unit_tet();
    m.points.push_back({1, 0, 0});  // duplicate of point 1, unused
    m.points.push_back({5, 5, 5});  // unreferenced
    const auto r = bake::validate(m);
    ASSERT_EQ(r.warnings.size(), 2u);
    EXPECT_NE(r.warnings[0].find("duplicate"), std::string::npos) << r.warnings[0];
    EXPECT_NE(r.warnings[1].find("2 points are used by no tetrahedron"), std::string::npos) << r.warnings[1];
}

TEST(Validate, ListsSeveralOffendersAndCountsTheRest) {
    auto m = bake::cube_mesh(3);
    m.source = "many.vtu";
    for (auto& t : m.tets)
        std::swap(t[0], t[1]);
    const auto e = error_of(m);
    EXPECT_NE(e.find(std::to_string(m.tets.size()) + " inverted"), std::string::npos) << e;
    EXPECT_NE(e.find("more"), std::string::npos) << e;
}

namespace {

/// The unit tet and a second tet on its face 0 1 2 with its apex at (0.3, 0.3, z): below the
/// face (z < 0) the two meet from opposite sides, above it (z > 0) they overlap.
TetMesh two_tets_on_a_face(double z) {
    TetMesh m = unit_tet();
    m.points.push_back({0.3, 0.3, z});
    if (z < 0)
        m.tets.push_back({0, 2, 1, 4});  // positively oriented below the face
    else
        m.tets.push_back({0, 1, 2, 4});
    return m;
}

}  // namespace

TEST(Validate, TwoTetsOnOppositeSidesOfAFaceAreAccepted) {
    auto m = two_tets_on_a_face(-0.5);
    EXPECT_NO_THROW(bake::validate(m));
    // Reoriented tets take part in the test with their new orientation.
    auto r = two_tets_on_a_face(-0.5);
    std::swap(r.tets[1][1], r.tets[1][2]);  // inverted; --reorient swaps it back
    bake::ValidateOptions o;
    o.reorient = true;
    EXPECT_NO_THROW(bake::validate(r, o));
    EXPECT_EQ(error_of(r, o), "");
}

TEST(Validate, AFoldIsRefusedNamingBothTetsAndTheFace) {
    const auto e = error_of(two_tets_on_a_face(0.5));
    EXPECT_NE(e.find("unit.vtu"), std::string::npos) << e;
    EXPECT_NE(e.find("1 interior faces whose two tetrahedra lie on the same side"), std::string::npos) << e;
    EXPECT_NE(e.find("face (nodes 0 1 2)"), std::string::npos) << e;
    EXPECT_NE(e.find("tet 0 (nodes 0 1 2 3) and tet 1 (nodes 0 1 2 4)"), std::string::npos) << e;
    EXPECT_NE(e.find("corners 3 and 4 are on the same side"), std::string::npos) << e;
    // The same fold with the corners listed in another (even) order, and a tet given twice.
    auto rotated = two_tets_on_a_face(0.5);
    rotated.tets[1] = {1, 2, 0, 4};
    EXPECT_NE(error_of(rotated).find("face (nodes 0 1 2)"), std::string::npos);
    auto twice = unit_tet();
    twice.tets.push_back(twice.tets[0]);
    const auto t = error_of(twice);
    EXPECT_NE(t.find("4 interior faces"), std::string::npos) << t;  // all four faces of the pair
}

TEST(Validate, AFaceOfThreeTetsIsRefusedNamingThemAll) {
    auto m = two_tets_on_a_face(-0.5);
    m.points.push_back({0.2, 0.2, 0.4});
    m.tets.push_back({0, 1, 2, 5});
    const auto e = error_of(m);
    EXPECT_NE(e.find("1 faces shared by more than two tetrahedra"), std::string::npos) << e;
    EXPECT_NE(
        e.find(
            "face (nodes 0 1 2) of tet 0 (nodes 0 1 2 3), tet 1 (nodes 0 2 1 4) and tet 2 (nodes 0 1 2 5)"),
        std::string::npos)
        << e;
}

TEST(Validate, GeneratedMeshesHaveNoFolds) {
    // Every interior face of these meshes is shared from opposite sides.
    for (auto m : {bake::cube_mesh(4), bake::wedge_stack(), bake::cut_cube_mesh(4)})
        EXPECT_NO_THROW(bake::validate(m));
}
