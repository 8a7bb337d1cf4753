// SPDX-License-Identifier: MIT
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tet_shapes.hpp"

using namespace stab::element;
using namespace stab::element::testing;
using stab::ConstraintKind;
using stab::ShapeClass;

namespace {

struct Canonical {
    const char* name;
    Corners x;
    ShapeClass expect;
};

std::vector<Canonical> canonical_shapes() {
    return {{"regular", regular_tet(1.0), ShapeClass::well_shaped},
            {"needle", needle(), ShapeClass::needle},
            {"wedge", wedge(), ShapeClass::wedge},
            {"spindle", spindle(), ShapeClass::spindle},
            {"sliver", sliver(), ShapeClass::sliver},
            {"cap", cap(), ShapeClass::cap}};
}

}  // namespace

TEST(Classify, CanonicalShapes) {
    for (const auto& c : canonical_shapes())
        EXPECT_EQ(classify(measure(c.x), 0.0), c.expect) << c.name;
}

TEST(Classify, InvariantUnderRotationScalingAndPermutation) {
    std::mt19937 rng(29);
    const auto perms = corner_permutations();
    for (const auto& c : canonical_shapes()) {
        for (int trial = 0; trial < 20; ++trial) {
            const Corners y = random_similarity(c.x, rng);
            for (const auto& p : perms)
                ASSERT_EQ(classify(measure(permuted(y, p)), 0.0), c.expect) << c.name << " trial " << trial;
        }
    }
}

TEST(Classify, StableUnderSmallJitter) {
    std::mt19937 rng(31);
    std::uniform_real_distribution<double> u(-0.005, 0.005);
    for (const auto& c : canonical_shapes()) {
        for (int trial = 0; trial < 50; ++trial) {
            Corners x = c.x;
            for (int i = 0; i < 4; ++i)
                for (int k = 0; k < 3; ++k)
                    x(k, i) += u(rng);
            EXPECT_EQ(classify(measure(x), 0.0), c.expect) << c.name;
        }
    }
}

TEST(Classify, SmallNeedsATypicalEdge) {
    const Geometry g = measure(regular_tet(0.1));
    EXPECT_EQ(classify(g, 0.0), ShapeClass::well_shaped);
    EXPECT_EQ(classify(g, 1.0), ShapeClass::small);
    EXPECT_EQ(classify(g, 0.2), ShapeClass::well_shaped);
    // A bad shape keeps its class however small it is.
    EXPECT_EQ(classify(measure(0.01 * sliver()), 1.0), ShapeClass::sliver);
}

TEST(Classify, WellShapedRandomTetsAreWellShaped) {
    std::mt19937 rng(37);
    for (int trial = 0; trial < 200; ++trial)
        EXPECT_EQ(classify(measure(random_similarity(jittered_regular(rng, 0.08), rng)), 0.0),
                  ShapeClass::well_shaped);
}

TEST(Classify, ThresholdsMoveTheBoundary) {
    const Geometry g = measure(cap());
    ClassifyThresholds loose;
    loose.flat_dihedral_deg = 179.9;
    loose.sharp_dihedral_deg = 0.1;
    EXPECT_EQ(classify(g, 0.0, loose), ShapeClass::well_shaped);
    ClassifyThresholds strict;
    strict.short_edge_ratio = 0.9;  // every edge of a cap is now "short" against the longest
    EXPECT_NE(classify(g, 0.0, strict), ShapeClass::cap);
}

TEST(ConstraintKind, PaperRule) {
    EXPECT_EQ(constraint_kind_for(ShapeClass::needle, 0), ConstraintKind::none);
    EXPECT_EQ(constraint_kind_for(ShapeClass::well_shaped, 1), ConstraintKind::whole_element);
    EXPECT_EQ(constraint_kind_for(ShapeClass::small, 1), ConstraintKind::whole_element);
    EXPECT_EQ(constraint_kind_for(ShapeClass::needle, 1), ConstraintKind::three_edges);
    EXPECT_EQ(constraint_kind_for(ShapeClass::wedge, 1), ConstraintKind::shortest_edge);
    EXPECT_EQ(constraint_kind_for(ShapeClass::spindle, 1), ConstraintKind::whole_element);
    EXPECT_EQ(constraint_kind_for(ShapeClass::sliver, 1), ConstraintKind::whole_element);
    EXPECT_EQ(constraint_kind_for(ShapeClass::cap, 1), ConstraintKind::shortest_height);
    for (int c = 0; c < stab::shape_class_count; ++c)
        EXPECT_EQ(constraint_kind_for(static_cast<ShapeClass>(c), 2), ConstraintKind::whole_element);
}

TEST(LocalConstraints, PickTheShortDistances) {
    std::mt19937 rng(41);
    const auto perms = corner_permutations();
    for (const auto& p : perms) {
        // Needle: the three edges among corners 0, 1, 2 (the short face), wherever they end up.
        {
            const Corners x = permuted(random_similarity(needle(), rng), p);
            const LocalConstraints lc = local_constraints(ConstraintKind::three_edges, measure(x));
            ASSERT_EQ(lc.edge_count, 3);
            int far = -1;  // the corner the needle's original corner 3 went to
            for (int i = 0; i < 4; ++i)
                if (p[i] == 3)
                    far = i;
            for (int k = 0; k < 3; ++k) {
                EXPECT_NE(edge_nodes[lc.edges[k]][0], far);
                EXPECT_NE(edge_nodes[lc.edges[k]][1], far);
            }
        }
        // Wedge: the short edge joins the original corners 2 and 3.
        {
            const Corners x = permuted(random_similarity(wedge(), rng), p);
            const LocalConstraints lc = local_constraints(ConstraintKind::shortest_edge, measure(x));
            ASSERT_EQ(lc.edge_count, 1);
            const int a = p[edge_nodes[lc.edges[0]][0]], b = p[edge_nodes[lc.edges[0]][1]];
            EXPECT_EQ(std::min(a, b), 2);
            EXPECT_EQ(std::max(a, b), 3);
        }
        // Cap: the apex is the original corner 3.
        {
            const Corners x = permuted(random_similarity(cap(), rng), p);
            const LocalConstraints lc = local_constraints(ConstraintKind::shortest_height, measure(x));
            EXPECT_EQ(lc.edge_count, 0);
            ASSERT_GE(lc.apex, 0);
            EXPECT_EQ(p[lc.apex], 3);
        }
    }
    const LocalConstraints all = local_constraints(ConstraintKind::whole_element, measure(sliver()));
    EXPECT_EQ(all.edge_count, 6);
    for (int e = 0; e < 6; ++e)
        EXPECT_EQ(all.edges[e], e);
    EXPECT_EQ(local_constraints(ConstraintKind::none, measure(sliver())).edge_count, 0);
}

TEST(Classify, DegenerateInputsGetAClass) {
    // Coincident, collinear and coplanar corners: finite measures and a valid class, no throw.
    const Corners cases[] = {
        corners({Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(0, 0, 0)}),
        corners({Vec3(0, 0, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)}),
        corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(3, 0, 0)}),
        corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0)}),
        corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0.3, 0.3, 0)}),
    };
    for (const Corners& x : cases) {
        const Geometry g = measure(x);
        for (double d : g.dihedral)
            EXPECT_TRUE(std::isfinite(d));
        for (double h : g.height)
            EXPECT_TRUE(std::isfinite(h));
        const auto c = static_cast<int>(classify(g, 1.0));
        EXPECT_GE(c, 0);
        EXPECT_LT(c, stab::shape_class_count);
        const LocalConstraints lc = local_constraints(ConstraintKind::shortest_height, g);
        EXPECT_GE(lc.apex, 0);
    }
    // A flat convex quadrilateral is a sliver, a flat point-in-triangle a cap.
    EXPECT_EQ(classify(measure(cases[3]), 0.0), ShapeClass::sliver);
    EXPECT_EQ(classify(measure(cases[4]), 0.0), ShapeClass::cap);
}

TEST(Classify, DocumentedBoundaries) {
    // A cap whose apex sits near a base corner has a short edge: a wedge, not a cap.
    EXPECT_EQ(
        classify(measure(corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 0.87, 0), Vec3(0.1, 0.06, 0.03)})),
                 0.0),
        ShapeClass::wedge);
    // Four corners near one line (a spike) are a spindle.
    EXPECT_EQ(
        classify(
            measure(corners({Vec3(0, 0, 0), Vec3(1, 0.02, 0), Vec3(2.0, 0, 0.03), Vec3(2.1, 0.01, -0.02)})),
            0.0),
        ShapeClass::spindle);
    // Moving the wedge's short edge towards the line of its opposite edge turns it into a spindle.
    const auto lifted = [](double y) {
        return corners({Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, y, -0.03), Vec3(0.5, y, 0.03)});
    };
    EXPECT_EQ(classify(measure(lifted(0.85)), 0.0), ShapeClass::wedge);
    EXPECT_EQ(classify(measure(lifted(0.1)), 0.0), ShapeClass::spindle);
}
